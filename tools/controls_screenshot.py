"""Screenshot of the SDT panel's Controls sub-panel, open, in a real Blender window -> docs/controls_panel.png.

    xvfb-run -a -s "-screen 0 1600x1000x24" blender --factory-startup --enable-event-simulate -p 0 0 1600 1000 \
        -noaudio --python tools/controls_screenshot.py [-- OUT.png]

As tools/panel_screenshot.py (the same window steps, tools/window_shot.py), with the Controls sub-panel registered
open (it is closed by default) and one real take made, so the "Regenerate a range" box names the selected take; the
sidebar is scrolled down (simulated wheel events) to the sub-panel. It crops the sidebar only.
"""

from __future__ import annotations

import sys
from pathlib import Path

import bpy  # noqa: TID251 (runs inside Blender)

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tools")]

from default_scene import open_default_scene  # noqa: E402
from window_shot import run_steps, save_crop  # noqa: E402  (tools/, beside this script)

OUT = Path(sys.argv[sys.argv.index("--") + 1]).resolve() if "--" in sys.argv[:-1] else REPO / "docs" / \
    "controls_panel.png"


def _view3d():
    window = bpy.context.window_manager.windows[0]
    area = max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    return window, area, next(r for r in area.regions if r.type == "UI"), next(
        r for r in area.regions if r.type == "WINDOW")


def _setup() -> None:
    from addon.ui import panels
    from sdt_core.data import DEMO_SPEECH

    panels.SDT_PT_controls.bl_options = set()  # open, for the picture
    open_default_scene(DEMO_SPEECH)
    scene = bpy.context.scene
    scene.sdt.arms_strength, scene.sdt.head_pitch, scene.sdt.silence = 0.8, 0.0872664626, "REST"
    scene.sdt.reduce_keys, scene.sdt.regen_first, scene.sdt.regen_last = True, 60, 120


def _steps():
    from addon.ui import run_status

    window, area, region, main = _view3d()
    area.spaces.active.show_region_ui = True
    for _ in range(3):
        area.tag_redraw()
        yield
    window, area, region, main = _view3d()
    x, y = region.x + region.width // 2, region.y + region.height // 2
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    for _ in range(8):
        window.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", x=x, y=y, ctrl=True)
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=main.x + 40, y=main.y + 40)
    for _ in range(4):
        area.tag_redraw()
        yield
    window, area, region, main = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=main):
        bpy.ops.sdt.generate_gestures("INVOKE_DEFAULT")
    while run_status.current() is not None:
        yield
    bpy.context.scene.sdt.take_index = 0
    window, area, region, main = _view3d()
    x, y = region.x + region.width // 2, region.y + region.height // 2
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    for _ in range(9):  # scroll the sidebar down to the Controls sub-panel
        window.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", x=x, y=y)
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=main.x + 40, y=main.y + 40)
    for _ in range(4):
        _view3d()[1].tag_redraw()
        yield
    window, area, region, _ = _view3d()
    save_crop(window, area, (region.x, region.x + region.width, area.y, area.y + area.height), OUT, "sdt_controls")
    print(f"wrote {OUT}")
    bpy.ops.wm.quit_blender()
    yield


_setup()
run_steps(_steps, 0.3)
