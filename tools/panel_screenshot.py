"""Screenshot of the SDT sidebar panel in a real Blender window -> docs/panel.png (tools/panel_screenshot.sh).

    xvfb-run -s "-screen 0 1600x1000x24" blender --factory-startup --enable-event-simulate -p 0 0 1600 1000 \
        --python tools/panel_screenshot.py [-- OUT.png]

Opens rigs/default_character/character.blend, registers the add-on, sets the audio to the bundled speech and the
armature to SDT_Character (so the "Rig map" sub-panel shows the detected map), opens the 3D view's sidebar and switches
it to the SDT tab, then makes two real takes with the panel's operator (a random one, then template row 3526 in
Combine; the default model and the core as the add-on finds them), and shoots the panel with its take list. Blender 3.4
has no ``Region.active_panel_category``, so the tab is chosen the way a user would: with simulated events
(``Window.event_simulate``, which needs ``--enable-event-simulate``): Ctrl+wheel over the sidebar steps through the
tabs and stops at the last one, SDT (add-on tabs come after the built-in ones). After a few redraws it saves a window
screenshot (``screen.screenshot``), crops it to the character and the sidebar (numpy, through ``bpy.data.images``),
writes the PNG and quits.
"""

from __future__ import annotations

import sys
from pathlib import Path

import bpy  # noqa: TID251 (runs inside Blender)

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tools")]

from window_shot import run_steps, save_crop  # noqa: E402  (tools/, beside this script)

from rigs import default_character  # noqa: E402  (after the path: rigs lives in the repository)

OUT = Path(sys.argv[sys.argv.index("--") + 1]).resolve() if "--" in sys.argv[:-1] else REPO / "docs" / "panel.png"
VIEWPORT_KEEP = 300  # pixels kept left of the viewport's centre (where the framed character stands)
STEP_S = 0.3


def _view3d():
    window = bpy.context.window_manager.windows[0]
    area = max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "UI")
    main = next(r for r in area.regions if r.type == "WINDOW")
    return window, area, region, main


def _setup() -> None:
    import addon

    bpy.ops.wm.open_mainfile(filepath=str(default_character.BLEND))
    if not hasattr(bpy.types.Scene, "sdt"):
        addon.register()
    from sdt_core.data import DEMO_SPEECH

    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    armature = bpy.data.objects["SDT_Character"]
    scene.sdt.audio_path = str(DEMO_SPEECH)
    scene.sdt.armature = armature
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj is armature)
    bpy.context.view_layer.objects.active = armature


def _steps():
    """A generator of actions; the timer runs one per call so Blender redraws in between."""
    window, area, region, main = _view3d()
    area.spaces.active.show_region_ui = True
    area.tag_redraw()
    yield
    window, area, region, main = _view3d()
    with bpy.context.temp_override(window=window, area=area, region=main):
        bpy.ops.view3d.view_selected()
    area.spaces.active.region_3d.view_distance *= 1.4
    yield
    # Ctrl+wheel over the sidebar: the next tab each time, stopping at the last one (no wrap for the wheel)
    window, area, region, main = _view3d()
    x, y = region.x + region.width // 2, region.y + region.height // 2
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    for _ in range(8):
        window.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", x=x, y=y, ctrl=True)
    # park the pointer over the viewport so no tooltip or highlight shows
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=main.x + 40, y=main.y + 40)
    for _ in range(4):
        area.tag_redraw()
        yield
    yield from _takes()
    _shot(OUT)
    print(f"wrote {OUT}")
    bpy.ops.wm.quit_blender()
    yield


def _takes():
    """Two real takes through the panel's operator (modal, as a click runs it)."""
    from addon.ui import run_status

    settings = bpy.context.scene.sdt
    for take_mode, row, blend in (("RANDOM", 0, "REPLACE"), ("TEMPLATE", 3526, "COMBINE")):
        settings.take_mode, settings.template_index, settings.layer_blend = take_mode, row, blend
        window, area, _, main = _view3d()
        with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=main):
            bpy.ops.sdt.generate_gestures("INVOKE_DEFAULT")
        while run_status.current() is not None:
            yield
    settings.take_mode, settings.template_index, settings.layer_blend = "TEMPLATE", 3526, "REPLACE"
    obj = bpy.data.objects[default_character.NAME]
    settings.take_index = len(obj.animation_data.nla_tracks) - 1
    bpy.context.scene.frame_set(60)
    for _ in range(4):
        _view3d()[1].tag_redraw()
        yield


def _shot(path: Path) -> None:
    """The character and the sidebar, cropped from a window screenshot, to ``path``."""
    window, area, region, _ = _view3d()
    x0 = area.x + area.width // 2 - VIEWPORT_KEEP
    box = (max(x0, area.x), region.x + region.width, area.y, area.y + area.height)
    save_crop(window, area, box, path, "sdt_panel")


_setup()
run_steps(_steps, STEP_S)
