"""Screenshot of the add-on's preferences after "Check setup", installed from its zip -> docs/preferences.png.

    tools/preferences_screenshot.sh [OUT.png]      (builds the zip, runs this in a Blender 3.4 window under Xvfb)

Installs the zip given after ``--`` the way a user does (``preferences.addon_install`` + enable, into the throw-away
user folders the shell script sets), presses "Check setup" (``sdt.check_setup``), turns the main window's largest
area into the Preferences editor on the add-on's entry (searched and expanded), saves a window screenshot cropped to
that area, and quits. Started without the project's environment, so it shows what a user with a plain Blender sees.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import addon_utils
import bpy  # noqa: TID251 (runs inside Blender)
import numpy as np

ZIP, OUT = (Path(p).resolve() for p in sys.argv[sys.argv.index("--") + 1 :])
MODULE = "sdt_gestures"
STEP_S = 0.3


def _area():
    window = bpy.context.window_manager.windows[0]
    return window, max(window.screen.areas, key=lambda a: a.width * a.height)


def _steps():
    window, _ = _area()
    window.event_simulate(type="ESC", value="PRESS")  # closes the splash screen
    window.event_simulate(type="ESC", value="RELEASE")
    yield
    bpy.ops.preferences.addon_install(filepath=str(ZIP))
    addon_utils.enable(MODULE, default_set=True)
    bpy.ops.sdt.check_setup()
    window, area = _area()
    area.type = "PREFERENCES"
    bpy.context.preferences.active_section = "ADDONS"
    bpy.context.window_manager.addon_search = "SDT"
    bpy.ops.preferences.addon_expand(module=MODULE)
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=area.x + 5, y=area.y + 5)  # no hover highlight
    for _ in range(4):
        area.tag_redraw()
        yield
    window, area = _area()
    shot = Path(tempfile.mkdtemp(prefix="sdt_shot_")) / "window.png"
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        bpy.ops.screen.screenshot(filepath=str(shot))
    _crop(shot, area)
    print(f"wrote {OUT}")
    bpy.ops.wm.quit_blender()
    yield


def _crop(shot: Path, area) -> None:
    image = bpy.data.images.load(str(shot))
    w, h = image.size
    px = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(px)
    px = px.reshape(h, w, 4)  # rows bottom-up, window coordinates
    x0, x1 = max(area.x, 0), min(area.x + area.width, w)
    y0, y1 = max(area.y, 0), min(area.y + area.height, h)
    crop = np.ascontiguousarray(px[y0:y1, x0:x1])
    out = bpy.data.images.new("sdt_preferences", width=x1 - x0, height=y1 - y0, alpha=False)
    out.pixels.foreach_set(crop.ravel())
    out.filepath_raw = str(OUT)
    out.file_format = "PNG"
    OUT.parent.mkdir(parents=True, exist_ok=True)
    out.save()


_STEPS = None


def _tick():
    global _STEPS
    if _STEPS is None:
        _STEPS = _steps()
    try:
        next(_STEPS)
    except StopIteration:
        return None
    return STEP_S


bpy.app.timers.register(_tick, first_interval=1.0, persistent=True)
