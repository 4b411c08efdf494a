"""Screenshots of the SDT sidebar panel in a real Blender window (tools/panel_screenshot.sh): docs/panel.png (the
panel with its take list and style browser) and docs/panel_progress.png (the progress bar during a Generate).

    xvfb-run -s "-screen 0 1600x1800x24" blender --factory-startup --enable-event-simulate -p 0 0 1600 1800 \
        --python tools/panel_screenshot.py [-- OUT.png [PROGRESS.png]]

Opens rigs/default_character/character.blend, registers the add-on, sets the audio to a copy of the bundled speech
in the system's temporary folder (so that no checkout's path shows in the field) and the armature to SDT_Character,
opens the 3D view's sidebar and switches it to the SDT tab, then makes two real takes with the panel's operator (a
random one, then template row 3526 in Combine; the default model and the core as the add-on finds them), measures
the styles of the browser's page around row 3526 (``sdt styles`` through the panel's Measure, added to the user's
style cache) and shoots the panel with its take list, A/B compare and style browser. Then it starts a third take
on 600 s of speech (long enough that the panel redraws while it runs) and shoots the panel once the progress bar
is past the first window of "Generating" (or, on a machine so loaded that Blender redraws less often than a window
takes, at "Lifting"; none when the run ended before the redraw), and cancels that take. The sidebar is widened by
dragging its edge with simulated mouse events, so that the take and style names read whole.
Blender 3.4 has no ``Region.active_panel_category``, so the tab is chosen the way a user would: with simulated events
(``Window.event_simulate``, which needs ``--enable-event-simulate``): Ctrl+wheel over the sidebar steps through the
tabs and stops at the last one, SDT (add-on tabs come after the built-in ones). After a few redraws it saves a window
screenshot (``screen.screenshot``), crops it to the character and the sidebar (numpy, through ``bpy.data.images``),
writes the PNG and quits.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import bpy  # noqa: TID251 (runs inside Blender)

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tools")]

from default_scene import open_default_scene  # noqa: E402
from window_shot import run_steps, save_crop  # noqa: E402  (tools/, beside this script)

from rigs import default_character  # noqa: E402  (after the path: rigs lives in the repository)

ARGS = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
OUT = Path(ARGS[0]).resolve() if ARGS else REPO / "docs" / "panel.png"
PROGRESS_OUT = Path(ARGS[1]).resolve() if len(ARGS) > 1 else OUT.with_name(f"{OUT.stem}_progress.png")
SPEECH = Path(tempfile.gettempdir()) / "speech" / "demo_speech.wav"  # a path of no checkout's, for the field
LONG_SPEECH = SPEECH.with_name("long_speech.wav")
BROWSER_ROW = 3526
LONG_SPEECH_S = 600.0
SIDEBAR_WIDEN = 170  # pixels added to the sidebar's width
VIEWPORT_KEEP = 300  # pixels kept left of the viewport's centre (where the framed character stands)
STEP_S = 0.3


def _view3d():
    window = bpy.context.window_manager.windows[0]
    area = max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "UI")
    main = next(r for r in area.regions if r.type == "WINDOW")
    return window, area, region, main


def _setup() -> None:
    from experiments.addon_bake import tiled_wav
    from sdt_core.data import DEMO_SPEECH

    SPEECH.parent.mkdir(exist_ok=True)
    shutil.copyfile(DEMO_SPEECH, SPEECH)
    tiled_wav(DEMO_SPEECH, LONG_SPEECH_S, LONG_SPEECH)
    open_default_scene(SPEECH)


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
    # Ctrl+wheel over the sidebar: the next tab each time, stopping at the last one (no wrap for the wheel); over a
    # field it would change the field instead, so other heights are tried until the SDT panel has drawn
    from addon.ui import panels

    drawn: list[float] = []
    original = panels.SDT_PT_generate.draw

    def draw(self, context):
        drawn.append(time.perf_counter())
        return original(self, context)

    panels.SDT_PT_generate.draw = draw
    for share in (0.5, 0.95, 0.75, 0.25, 0.05):
        window, area, region, main = _view3d()
        x, y = region.x + region.width // 2, region.y + int(region.height * share)
        window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        for _ in range(8):
            window.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", x=x, y=y, ctrl=True)
        for _ in range(3):
            area.tag_redraw()
            yield
        if drawn:
            break
    panels.SDT_PT_generate.draw = original
    print(f"SDT tab {'shown' if drawn else 'NOT shown'}")
    # a wider sidebar (names in the lists readable): drag its left edge to the left. With region overlap (the
    # default) the edge's action zone lies a few pixels inside the sidebar, so offsets are tried until one drags
    window, area, region, main = _view3d()
    narrow = region.width
    for inset in (6, 8, 4, 10, 2, 12):
        edge, mid = region.x + inset, region.y + region.height // 2
        window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=edge, y=mid)
        yield
        window.event_simulate(type="LEFTMOUSE", value="PRESS", x=edge, y=mid)
        yield
        for step in range(1, 11):
            window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=edge - SIDEBAR_WIDEN * step // 10, y=mid)
            yield
        window.event_simulate(type="LEFTMOUSE", value="RELEASE", x=edge - SIDEBAR_WIDEN, y=mid)
        yield
        window, area, region, main = _view3d()
        if region.width > narrow + SIDEBAR_WIDEN // 2:
            break
    print(f"sidebar {narrow} px wide, now {region.width} px")
    # park the pointer over the viewport so no tooltip or highlight shows
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=main.x + 40, y=main.y + 40)
    for _ in range(4):
        area.tag_redraw()
        yield
    yield from _takes()
    yield from _browser()
    _shot(OUT)
    print(f"wrote {OUT}")
    yield from _progress()
    SPEECH.unlink(missing_ok=True)
    LONG_SPEECH.unlink(missing_ok=True)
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


def _browser():
    """The style browser on the page with row 3526, its rows measured; A/B compare set up between the two takes."""
    from addon.ui import style_browser

    settings = bpy.context.scene.sdt
    settings.style_sort, settings.style_filter, settings.style_goto = "ROW", "", BROWSER_ROW
    page = style_browser.current_page(bpy.context)
    window, area, _, main = _view3d()
    rows = f"{page.rows[0]}-{page.rows[-1]}"
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=main):
        bpy.ops.sdt.measure_styles("INVOKE_DEFAULT", rows=rows)
    while style_browser.measuring() is not None:
        yield
    print(f"measured rows {rows}: {[style_browser.style_name(bpy.context, r) for r in page.rows]}")
    obj = bpy.data.objects[default_character.NAME]
    first = obj.animation_data.nla_tracks[0].name
    settings.compare_with = first
    for _ in range(6):
        _view3d()[1].tag_redraw()
        yield


def _progress():
    """A take on 600 s of speech: the panel shot past the first window of "Generating", then Cancel."""
    from addon.ui import run_status

    settings = bpy.context.scene.sdt
    settings.audio_path, settings.take_mode = str(LONG_SPEECH), "RANDOM"
    window, area, _, main = _view3d()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=main):
        bpy.ops.sdt.generate_gestures("INVOKE_DEFAULT")
    status = run_status.current()
    seen = []
    while status is not None and not ((status.stage == "generating" and status.fraction > 0.15)
                                      or status.stage == "lifting"):
        if not seen or seen[-1] != status.label():
            seen.append(status.label())
        yield
        status = run_status.current()
    print(f"progress seen: {seen}")
    if status is None:
        print("the run ended before the progress bar was past the first window: no progress shot")
        return
    for _ in range(2):  # the panel redrawn with the bar at this fraction
        area.tag_redraw()
        yield
    if run_status.current() is None:  # the bar is gone: the window shows the finished take instead
        print("the run ended before the panel was redrawn: no progress shot")
        return
    print(f"progress at the shot: {status.label()}")
    _shot(PROGRESS_OUT, top_only=True)
    print(f"wrote {PROGRESS_OUT}")
    status.cancel = True
    while run_status.current() is not None:
        yield


def _shot(path: Path, top_only: bool = False) -> None:
    """The character and the sidebar, cropped from a window screenshot, to ``path``."""
    window, area, region, _ = _view3d()
    x0 = area.x + area.width // 2 - VIEWPORT_KEEP
    box = (max(x0, area.x), region.x + region.width, area.y, area.y + area.height)
    if top_only:  # the sidebar's upper part (the main panel with the bar), beside the character
        box = (box[0], box[1], area.y + area.height - 1000, box[3])
    save_crop(window, area, box, path, "sdt_panel")


_setup()
run_steps(_steps, STEP_S)
