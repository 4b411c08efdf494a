"""Screenshot of the add-on's preferences after "Check setup", installed from its zip -> docs/preferences.png.

    tools/preferences_screenshot.sh [OUT.png]      (builds the zip, runs this in a Blender 3.4 window under Xvfb)

Installs the zip given after ``--`` the way a user does (``preferences.addon_install`` + enable, into the throw-away
user folders the shell script sets), presses "Check setup" (``sdt.check_setup``), turns the main window's largest
area into the Preferences editor on the add-on's entry (searched and expanded), saves a window screenshot cropped to
that area, and quits. Started without the project's environment, so it shows what a user with a plain Blender sees.
"""

from __future__ import annotations

import sys
from pathlib import Path

import addon_utils
import bpy  # noqa: TID251 (runs inside Blender)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from window_shot import run_steps, save_crop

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
    save_crop(window, area, (area.x, area.x + area.width, area.y, area.y + area.height), OUT, "sdt_preferences")
    print(f"wrote {OUT}")
    bpy.ops.wm.quit_blender()
    yield


run_steps(_steps, STEP_S)
