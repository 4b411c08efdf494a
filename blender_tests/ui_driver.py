"""The add-on's interactive path in a real Blender window (scripts/ui_tests.sh runs this under Xvfb).

    xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --enable-event-simulate -noaudio \
        -p 0 0 1600 900 --python blender_tests/ui_driver.py -- RESULT.json

Everything is driven from ``bpy.app.timers`` (a generator, one step per tick, so Blender keeps running its event
loop in between), with a window / VIEW_3D area / WINDOW region context override, so that
``bpy.ops.sdt.generate_gestures('INVOKE_DEFAULT')`` takes the modal path a user's click takes. Blender 3.4's Python
has no torch: the operator runs the core as a worker process (the repository's ``.venv/bin/python``).

Checks (one ``PASS``/``FAIL`` line each, then ``ui tests: N passed, M failed``; RESULT.json holds the same):

1. a modal run completes (RUNNING_MODAL, then FINISHED), a new action named after the audio is on its own NLA track
   and the user's action (a leg and an arm key) is pushed down onto its own track just below it, playback is
   synced to the audio, the bones move over frames, the driver's own 0.05 s timer kept ticking while the worker
   ran, progress was reported;
2. one ``ed.undo`` removes exactly the result (action, tracks, sound strip, frame range; the user's action is the
   active action again);
3. Esc (a simulated ESC press), and the panel's Cancel, while the worker runs: the worker's process group is gone,
   nothing changed, the status text and the panel's progress are cleared; Cancel pressed at once, while the core
   is being started, ends the run too and cancels the job that starts late;
3c. a 120 s take: the bake runs in the window's timer over several slices with progress between them (one undo
   removes it); the same take with Esc pressed right after the first bake slice that made its action (half
   made): cancelled with no slice after it, nothing changed;
4. an unreadable audio file in modal mode: an error is reported and nothing changed;
5. the style browser's Measure in the window (modal, ``sdt styles`` in the core's Python, into a temporary cache):
   Blender keeps running, the rows get names; Add > Armature > SDT character at the cursor is one undo step;
6. a speech file dropped (``sdt.drop_speech``, what the 4.1+ FileHandler runs): Generate goes on modal, one take
   from that file, and one undo removes it and brings the panel's previous audio file back.

What the operator reports is observed from outside, without hooks in the product code: the operator class's
``_status`` (status and header text), ``_progress_value`` (what goes to ``WindowManager.progress_update``, which
cannot be read back), ``_prepare`` (the job, its worker process and folder) and ``modal`` (events, the result) are
wrapped on the class here. Reports are read back from an Info editor (the bottom timeline is turned into one). The
driver quits Blender itself (a watchdog quits after ``WATCHDOG_S``); the shell script adds an outer ``timeout``.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

import bpy

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

# after the path: the add-on package lives in the repository
import addon  # noqa: E402
from addon import blender_compat  # noqa: E402
from addon.core_link import warm_worker  # noqa: E402
from addon.ui import generate_operator, run_status  # noqa: E402
from rigs import default_character  # noqa: E402

RESULT = Path(sys.argv[sys.argv.index("--") + 1]) if "--" in sys.argv[:-1] else None
CHARACTER = default_character.BLEND
SOURCE = REPO / "sdt_core" / "data" / "demo_speech.wav"
ARMATURE = default_character.NAME
CLIP_S = 4.0
LONG_CLIP_S = 40.0  # the cancelled runs: long enough that the take cannot end between two ticks of a loaded machine
# the bake in slices: on the quiet machine (2026-12-25) a 40 s take's bake fitted in 2 slices of 0.05 s, under the 3
# the check asks for; a 120 s take's took 4
BAKE_CLIP_S = 120.0
FPS = 24
START = 11
TICK_S = 0.05
RUN_TIMEOUT_S = 90.0
WATCHDOG_S = 480.0
PRIOR = "user animation"

T0 = time.perf_counter()
TMP = Path(tempfile.mkdtemp(prefix="sdt_ui_test_"))
results: list[dict] = []
numbers: dict = {}


def say(text: str) -> None:
    print(text, flush=True)


def check(name: str, ok: bool, detail: str = "") -> bool:
    results.append({"check": name, "ok": bool(ok), "detail": detail})
    say(f"[ui-test] {'PASS' if ok else 'FAIL'} {name}" + (f": {detail}" if detail else ""))
    return bool(ok)


# --- reports: read back from an Info editor (the window manager's report list has no Python API) -------------

def _info_area():
    window = bpy.context.window_manager.windows[0]
    area = next((a for a in window.screen.areas if a.type == "INFO"), None)
    if area is None:  # the smallest editor that is not the 3D view (the timeline) becomes an Info editor
        area = min((a for a in window.screen.areas if a.type != "VIEW_3D"), key=lambda a: a.width * a.height)
        area.type = "INFO"
    return window, area, next(r for r in area.regions if r.type == "WINDOW")


def take_reports() -> list[str]:
    """The message lines of every report in the window manager's list since the last call (the list is emptied).

    The Info editor's operators are the only way to read the list from Python in 3.4: select all, copy to the
    clipboard (messages only: the type is not copied and the editor's type filter does not apply to its
    operators), delete. Lines of the operator log (``bpy.ops....``) are left out.
    """
    window, area, region = _info_area()
    wm = bpy.context.window_manager
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        bpy.ops.info.select_all(action="SELECT")
        wm.clipboard = ""
        bpy.ops.info.report_copy()
        text = wm.clipboard
        bpy.ops.info.report_delete()
    return [line for line in text.splitlines() if line.strip() and not line.startswith("bpy.ops.")]


# --- observation (wrapping, test side only) -------------------------------------------------------------------

class Observed:
    """What the operator did, recorded by wrappers around its methods and ``Job.poll``."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.op = None
        self.job = None
        self.status: list[str | None] = []
        self.reports: list[str] = []
        self.progress: list[tuple[str, int, int, int]] = []  # stage, done, total, value passed to progress_update
        self.modal_returns: list[str] = []
        self.timer_events = 0
        self.ended: str | None = None
        self.end_event = None
        self.events: list = []
        self.end_t = self.end_call_s = 0.0
        self.timer_after = self.work_dir_after = self.work_dir = None
        self.starting = None  # the operator's StartingJob
        self.panel: list[str] = []  # what the panel's progress bar said, tick by tick (run_status)
        self.panel_fractions: list[float] = []
        self.bake_slices: list[tuple[float, float]] = []  # (start, seconds) of each modal call that baked a slice
        # (3c) press Esc right after the first bake slice that made the take's action (not in esc_in_bake)
        self.esc_in_bake: set[str] | None = None
        self.actions_at_esc: list[str] = []
        self.esc_after_slices = 0


OBS = Observed()
OP = generate_operator.SDT_OT_generate_gestures


def _install_wrappers() -> None:
    orig_status, orig_prepare, orig_modal = OP._status, OP._prepare, OP.modal
    orig_value = OP._progress_value

    def status(self, context, text):
        OBS.status.append(text)
        return orig_status(self, context, text)

    def prepare(self, context):
        OBS.op = self
        ok = orig_prepare(self, context)
        OBS.work_dir = self._work_dir  # the job starts in a thread: OBS.job is set once the operator has it
        OBS.starting = self._starting
        return ok

    def modal(self, context, event):
        if event.type == "TIMER":
            OBS.timer_events += 1
        OBS.events.append(event.type)
        start = time.perf_counter()
        out = orig_modal(self, context, event)
        if out != {"PASS_THROUGH"} and out != {"RUNNING_MODAL"}:
            OBS.ended = ",".join(sorted(out))
            OBS.end_t, OBS.end_call_s = time.perf_counter(), time.perf_counter() - start
            OBS.end_event = event.type
            OBS.timer_after, OBS.work_dir_after = self._timer, self._work_dir
        OBS.modal_returns.append(",".join(sorted(out)))
        return out

    def progress_value(self, progress):
        value = orig_value(self, progress)
        if not OBS.progress or OBS.progress[-1] != (progress.stage, progress.done, progress.total, value):
            OBS.progress.append((progress.stage, progress.done, progress.total, value))
        return value

    orig_slice = OP._bake_slice

    def bake_slice(self, context):
        start = time.perf_counter()
        out = orig_slice(self, context)
        OBS.bake_slices.append((start, time.perf_counter() - start))
        actions = sorted(a.name for a in bpy.data.actions)
        if (OBS.esc_in_bake is not None and not OBS.actions_at_esc and out == {"RUNNING_MODAL"}
                and set(actions) - OBS.esc_in_bake):
            OBS.actions_at_esc, OBS.esc_after_slices = actions, len(OBS.bake_slices)
            window, _, _ = _view3d()
            window.event_simulate(type="ESC", value="PRESS")
            window.event_simulate(type="ESC", value="RELEASE")
        return out

    OP._status, OP._prepare, OP.modal, OP._progress_value = status, prepare, modal, progress_value
    OP._bake_slice = bake_slice


# --- scene helpers ---------------------------------------------------------------------------------------------

def _view3d():
    window = bpy.context.window_manager.windows[0]
    area = max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    return window, area, region


def _override():
    window, area, region = _view3d()
    return bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region)


def snapshot() -> dict:
    """Everything a generation may change."""
    scene = bpy.context.scene
    obj = bpy.data.objects[ARMATURE]
    strips = blender_compat.sequencer_strips(scene) if scene.sequence_editor is not None else []
    action = obj.animation_data.action if obj.animation_data else None
    return {
        "objects": sorted(o.name for o in bpy.data.objects),
        "actions": sorted(a.name for a in bpy.data.actions),
        "constraints": sum(len(pb.constraints) for o in bpy.data.objects if o.pose for pb in o.pose.bones),
        "sounds": sorted(s.name for s in bpy.data.sounds),
        "strips": sorted(s.name for s in strips),
        "frame_range": [scene.frame_start, scene.frame_end],
        "frame_current": scene.frame_current,
        "armature_action": action.name if action else None,
        "tracks": [t.name for t in obj.animation_data.nla_tracks] if obj.animation_data else [],
        "playback": [scene.sync_mode, scene.use_audio_scrub],
        "prior_fake_user": bpy.data.actions[PRIOR].use_fake_user if PRIOR in bpy.data.actions else None,
        "mode": obj.mode,
    }


def _diff(a: dict, b: dict) -> str:
    return "; ".join(f"{k}: {a[k]} -> {b[k]}" for k in a if a[k] != b.get(k)) or "none"


def bone_motion(obj, first: int, last: int) -> float:
    """Largest distance (m) any bone's head travels from its place at ``first`` over frames first..last."""
    scene = bpy.context.scene
    keep = scene.frame_current
    ref, most = None, 0.0
    for frame in range(first, last + 1, 4):
        scene.frame_set(frame)
        heads = [pb.head.copy() for pb in obj.pose.bones]
        if ref is None:
            ref = heads
        most = max(most, max((h - r).length for h, r in zip(heads, ref, strict=False)))
    scene.frame_set(keep)
    return most


def group_alive(pid: int) -> bool:
    try:
        os.killpg(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def setup() -> None:
    # 16-bit PCM from the float source, stdlib + numpy (3.4 has no soundfile)
    from experiments.addon_bake import tiled_wav

    bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
    if not hasattr(bpy.types.Scene, "sdt"):
        addon.register()
    clip = tiled_wav(SOURCE, CLIP_S, TMP / "ui_clip.wav")
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    scene.frame_start, scene.frame_end, scene.frame_current = 1, 20, 1
    settings = scene.sdt
    settings.audio_source = "FILE"
    settings.audio_path = str(clip)
    settings.take_mode = "TEMPLATE"
    settings.template_index = 0
    settings.start_frame = START
    obj = bpy.data.objects[ARMATURE]
    settings.armature = obj
    for o in bpy.context.view_layer.objects:
        o.select_set(o is obj)
    bpy.context.view_layer.objects.active = obj
    # the user's own animation, which the run must keep and one undo must bring back
    prior = blender_compat.new_action(PRIOR, obj)
    bone = "thigh.L"  # a leg key: it must keep playing under the take
    curve = blender_compat.new_fcurve(prior, f'pose.bones["{bone}"].location', 0, bone)
    curve.keyframe_points.insert(1, 0.0)
    curve.keyframe_points.insert(20, 0.01)
    arm = "upper_arm.L"  # and an arm key, as a rig's own clip has: the run pushes the action down below the take
    curve = blender_compat.new_fcurve(prior, f'pose.bones["{arm}"].location', 1, arm)
    curve.keyframe_points.insert(1, 0.0)
    blender_compat.assign_action(obj, prior)
    numbers["clip"] = str(clip)
    numbers["long_clip"] = str(tiled_wav(SOURCE, LONG_CLIP_S, TMP / "ui_long_clip.wav"))
    numbers["bake_clip"] = str(tiled_wav(SOURCE, BAKE_CLIP_S, TMP / "ui_bake_clip.wav"))


# --- the steps -------------------------------------------------------------------------------------------------

def _invoke() -> tuple[set, float]:
    OBS.reset()
    take_reports()
    start = time.perf_counter()
    with _override():
        out = bpy.ops.sdt.generate_gestures("INVOKE_DEFAULT")
    return out, time.perf_counter() - start


def _wait_for_end(ticks: list):
    """Yield ticks until the modal operator ended (or RUN_TIMEOUT_S); ``ticks`` gets each tick's time."""
    start = time.perf_counter()
    while OBS.ended is None and time.perf_counter() - start < RUN_TIMEOUT_S:
        ticks.append(time.perf_counter())
        _sample_panel()
        yield TICK_S
    _sample_panel()
    OBS.reports = take_reports()


def _sample_panel() -> None:
    """What the panel shows now: the run's progress label and fraction (the job too, once the operator has it)."""
    status = run_status.current()
    if status is not None:
        if not OBS.panel or OBS.panel[-1] != status.label():
            OBS.panel.append(status.label())
        OBS.panel_fractions.append(status.fraction)
    if OBS.op is not None and OBS.ended is None:  # a finished operator's Python object is gone (ReferenceError)
        try:
            job = OBS.op._job
        except ReferenceError:
            return
        if job is not None:
            OBS.job = job


def _wait_for_job():
    """Yield ticks until the operator has its job (started in a thread), the run ended, or RUN_TIMEOUT_S."""
    start = time.perf_counter()
    while OBS.job is None and OBS.ended is None and time.perf_counter() - start < RUN_TIMEOUT_S:
        _sample_panel()
        yield TICK_S


def _cancel_while_running(how: str, base: dict):
    """A run cancelled by ``how`` ("Esc": a simulated key press; "Cancel button": the panel's operator) while its
    worker loads: the worker's process group ends, nothing changes, the status and panel are cleared."""
    out, _ = _invoke()
    if not check(f"{how}: invoke returns RUNNING_MODAL", out == {"RUNNING_MODAL"}, str(out)):
        return
    yield from _wait_for_job()  # pressed at once: on a loaded machine the driver's ticks may come seconds apart
    job = OBS.job
    pid = job.process.pid if job is not None and job.process is not None else None
    running = pid is not None and job.process.poll() is None and OBS.ended is None
    if how == "Esc":
        window, _, _ = _view3d()
        window.event_simulate(type="ESC", value="PRESS")
        window.event_simulate(type="ESC", value="RELEASE")
    elif run_status.current() is not None:  # the panel's button (its poll: a run in progress)
        with _override():
            bpy.ops.sdt.cancel_generation()
    pressed_at = time.perf_counter()
    yield from _wait_for_end([])
    key = "esc" if how == "Esc" else "button"
    numbers[f"{key}_to_cancel_s"] = round(OBS.end_t - pressed_at, 3)
    numbers[f"{key}_modal_call_s"] = round(OBS.end_call_s, 3)
    cancelled = snapshot()
    warned = any("generation cancelled" in m for m in OBS.reports)
    check(f"{how} cancels the modal run", running and OBS.ended == "CANCELLED" and warned
          and (how != "Esc" or OBS.end_event == "ESC"),
          f"worker running then: {running}; operator ended {OBS.ended} on {OBS.end_event}"
          f" {numbers[f'{key}_to_cancel_s']} s later; reports {OBS.reports}")
    code = job.process.poll() if job is not None and job.process is not None else None
    check(f"{how}: the worker was terminated and its process group is gone",
          pid is not None and code == -signal.SIGTERM and not group_alive(pid), f"pid {pid}, exit code {code}")
    check(f"{how}: the scene is unchanged", cancelled == base, _diff(base, cancelled))
    check(f"{how}: status text and panel progress cleared, timer removed, work folder removed",
          bool(OBS.status) and OBS.status[-1] is None and OBS.timer_after is None and OBS.work_dir_after is None
          and not Path(OBS.work_dir).exists() and run_status.current() is None,
          f"last status {OBS.status[-1:]}, work folder exists {Path(OBS.work_dir).exists()}")


def _bake_in_slices(base: dict):
    """A 120 s take baked in the window: the bake spreads over the timer's ticks (the window redraws between its
    slices); then the same take again with Esc pressed after the first slice: nothing changes."""
    bpy.context.scene.sdt.audio_path = numbers["bake_clip"]
    out, _ = _invoke()
    if not check("bake in slices: invoke returns RUNNING_MODAL", out == {"RUNNING_MODAL"}, str(out)):
        return
    yield from _wait_for_end([])
    slices = list(OBS.bake_slices)
    starts = [t for t, _ in slices]
    gaps = [b - a for a, b in itertools.pairwise(starts)]
    numbers.update(bake_slices=len(slices), bake_slice_longest_s=round(max(d for _, d in slices), 3) if slices
                   else None, bake_slice_gap_median_s=round(sorted(gaps)[len(gaps) // 2], 3) if gaps else None,
                   bake_progress=[p[3] for p in OBS.progress if p[0] == "baking"])
    check("bake in slices: the 120 s take was baked over several timer ticks, with progress between them",
          OBS.ended == "FINISHED" and len(slices) >= 3
          and len({p[3] for p in OBS.progress if p[0] == "baking"}) >= 2,
          f"ended {OBS.ended}; {len(slices)} slices, longest {numbers['bake_slice_longest_s']} s, median gap "
          f"{numbers['bake_slice_gap_median_s']} s; baking progress {numbers['bake_progress']}")
    with _override():
        bpy.ops.ed.undo()
    yield 1.5
    check("bake in slices: one undo removes the take", snapshot() == base, _diff(base, snapshot()))
    # the undo also put back the panel's audio as the setup had it (the 4 s clip, baked in one slice): the 120 s one
    bpy.context.scene.sdt.audio_path = numbers["bake_clip"]
    try:
        out, _ = _invoke()
        OBS.esc_in_bake = set(base["actions"])  # after _invoke's reset; the bake comes on a later tick
        if out == {"RUNNING_MODAL"}:
            yield from _wait_for_end([])
    finally:
        OBS.esc_in_bake = None
    cancelled = snapshot()
    half_made = sorted(set(OBS.actions_at_esc) - set(base["actions"]))
    check("Esc during the bake: the run is cancelled at the next event, with the take's action half made",
          OBS.ended == "CANCELLED" and OBS.end_event == "ESC" and bool(half_made)
          and len(OBS.bake_slices) == OBS.esc_after_slices,
          f"ended {OBS.ended} on {OBS.end_event}; Esc after slice {OBS.esc_after_slices}, {len(OBS.bake_slices)} "
          f"slice(s) in all; new actions then {half_made}; reports {OBS.reports}")
    check("Esc during the bake: the scene is unchanged (no action, track or sound strip; the user's action back)",
          cancelled == base, _diff(base, cancelled))


def steps():
    with _override():
        bpy.ops.ed.undo_push(message="SDT UI test: setup")
    yield 0.5
    base = snapshot()
    numbers["baseline"] = base
    take_reports()  # the Info editor is ready; the list is empty
    idle: list[float] = []
    t = time.perf_counter()
    while time.perf_counter() - t < 1.0 or len(idle) < 10:
        idle.append(time.perf_counter())
        yield TICK_S
    numbers["idle_ticks_per_s"] = round((len(idle) - 1) / (idle[-1] - idle[0]), 1)
    numbers["idle_first_gaps_s"] = [round(b - a, 3) for a, b in itertools.pairwise(idle)][:5]

    # (1) a modal run
    out, invoke_s = _invoke()
    numbers["invoke_s"] = round(invoke_s, 2)
    check("invoke returns RUNNING_MODAL", out == {"RUNNING_MODAL"}, f"{out} after {invoke_s:.2f} s in invoke")
    if out != {"RUNNING_MODAL"}:
        return
    check("the first click returns at once (the core starts in a thread)", invoke_s < 1.5,
          f"invoke took {invoke_s:.2f} s")
    ticks: list[float] = []
    started = time.perf_counter()
    yield from _wait_for_end(ticks)
    run_s = time.perf_counter() - started
    job = OBS.job
    numbers["mode"] = job.mode if job is not None else None
    numbers["panel"] = OBS.panel
    shown = {label.split(" (")[0].rstrip("0123456789/ ") for label in OBS.panel}
    check("the panel showed the progress with the stages' names, never going back",
          "Starting the core" in shown and bool({"Loading the model", "Generating", "Lifting to 3-D"} & shown)
          and OBS.panel_fractions == sorted(OBS.panel_fractions) and run_status.current() is None,
          f"labels {OBS.panel}; panel cleared at the end: {run_status.current() is None}")
    after = snapshot()
    gaps = [b - a for a, b in itertools.pairwise(ticks)]
    numbers.update(run_s=round(run_s + invoke_s, 2), driver_ticks=len(ticks), modal_timer_events=OBS.timer_events,
                   max_tick_gap_s=round(max(gaps), 3) if gaps else None,
                   progress=[list(p) for p in OBS.progress], status_updates=len(OBS.status),
                   status=list(dict.fromkeys(OBS.status)), reports=OBS.reports)
    check("modal run finishes", OBS.ended == "FINISHED",
          f"{OBS.ended} after {run_s + invoke_s:.1f} s ({job.mode} core); reports {OBS.reports}")
    expected = f"{Path(numbers['clip']).stem} row 0"
    new = sorted(set(after["actions"]) - set(base["actions"]))
    check("one new action named after the audio, on its own NLA track",
          new == [expected] and after["tracks"] == [*base["tracks"], PRIOR, expected],
          f"new {new}, tracks {after['tracks']}, expected {expected!r}")
    check("the user's action (it keys an arm) pushed down onto its own track below the take, as it was",
          after["armature_action"] is None and after["prior_fake_user"] == base["prior_fake_user"]
          and any(PRIOR in r and "pushed down" in r for r in OBS.reports),
          f"assigned {after['armature_action']!r}, fake user {after['prior_fake_user']}, reports {OBS.reports}")
    check("playback set to Sync to Audio with scrubbing", after["playback"] == ["AUDIO_SYNC", True],
          f"{base['playback']} -> {after['playback']}")
    obj = bpy.data.objects[ARMATURE]
    moved = bone_motion(obj, START, START + int(CLIP_S * FPS) - 1)
    check("bones move over the frames", moved > 0.01, f"largest bone-head travel {moved:.3f} m")
    check("sound strip added, frame range extended",
          len(after["strips"]) == len(base["strips"]) + 1
          and after["frame_range"] == [1, START + int(CLIP_S * FPS) - 1],
          f"strips {after['strips']}, frame range {after['frame_range']}")
    check("no helper objects or constraints left",
          after["objects"] == base["objects"] and after["constraints"] == base["constraints"])
    rate = len(ticks) / run_s
    longest = max(gaps) if gaps else run_s
    check("Blender not blocked while the worker ran (its timers kept firing)",
          len(ticks) >= 10 and OBS.timer_events >= 5 and longest < max(1.0, 0.5 * run_s),
          f"{len(ticks)} driver ticks ({TICK_S} s timer; {rate:.1f}/s, idle {numbers['idle_ticks_per_s']}/s) and"
          f" {OBS.timer_events} modal TIMER events in {run_s:.1f} s, longest gap {longest:.2f} s;"
          f" invoke itself took {invoke_s:.2f} s")
    values = [p[3] for p in OBS.progress]
    stages = [p[0] for p in OBS.progress]
    # the stages seen are those current at a poll: on a loaded machine (ticks seconds apart) a short stage, or all
    # after "loading model", can fall between two polls, so any of the worker's stages counts
    worker_stages = {"loading model", "generating", "lifting"}
    check("progress reported (progress_update values and status text)",
          len(OBS.progress) >= 2 and bool(worker_stages & set(stages))
          and any(s and s.split(" ")[1] in ("loading", "generating", "lifting") for s in OBS.status if s),
          f"{len(OBS.progress)} distinct updates, values {values} of 0..{blender_compat.progress_scale()}, "
          f"stages {stages}")
    check("progress never goes backwards", values == sorted(values), f"values {values}")
    check("status text cleared at the end", bool(OBS.status) and OBS.status[-1] is None, f"last {OBS.status[-1:]}")
    if job.mode == "subprocess (warm)":  # the warm worker stays for the next take, idle
        server = warm_worker.workers().get(job.process.args[0]) if job.process is not None else None
        check("the warm worker is idle and ready for the next take after the run",
              server is not None and server.alive and not server.busy and server.proc is job.process,
              f"pid {job.process.pid if job.process is not None else None}")
    else:
        check("worker process gone after the run", job.process is None or job.process.poll() is not None)
    check("work folder removed", OBS.work_dir is not None and not Path(OBS.work_dir).exists()
          and OBS.work_dir_after is None and OBS.timer_after is None, str(OBS.work_dir))
    yield 0.3

    # (2) one undo removes exactly the result
    with _override():
        undo = bpy.ops.ed.undo()
    yield 0.3
    undone = snapshot()
    check("one ed.undo restores the scene as it was before the run", undo == {"FINISHED"} and undone == base,
          f"{undo}; differences: {_diff(base, undone)}")
    check("after undo: the new action and its track are gone, the user's action is assigned",
          expected not in bpy.data.actions and undone["armature_action"] == PRIOR
          and undone["tracks"] == base["tracks"],
          f"actions {undone['actions']}, tracks {undone['tracks']}, assigned {undone['armature_action']!r}")
    with _override():
        redo = bpy.ops.ed.redo()
    yield 0.3
    redone = snapshot()
    check("ed.redo brings the result back", redo == {"FINISHED"} and redone["tracks"] == after["tracks"]
          and redone["strips"] == after["strips"], f"{redo}; tracks {redone['tracks']!r}")
    with _override():
        bpy.ops.ed.undo()
    yield 0.3
    check("undo again: back to the scene before the run", snapshot() == base, _diff(base, snapshot()))
    yield 1.5  # the first redraws after an undo rebuild the draw caches (slow in Xvfb's software GL)

    # (3) Esc, then the panel's Cancel, while the worker runs. A warm worker finishes a 4 s clip in a fraction of a
    # second, so each run starts from a cold one (as the first take of a session does): the cancel lands while it
    # loads torch and the model.
    bpy.context.scene.sdt.audio_path = numbers["long_clip"]
    for how in ("Esc", "Cancel button"):
        warm_worker.close_all()
        yield from _cancel_while_running(how, base)
        yield 0.3

    # (3b) the panel's Cancel at once, while the core is still being started (before the operator has a job)
    out, _ = _invoke()
    if check("cancel while starting: invoke returns RUNNING_MODAL", out == {"RUNNING_MODAL"}, str(out)):
        with _override():
            pressed = bpy.ops.sdt.cancel_generation()
        yield from _wait_for_end([])
        starting = OBS.starting
        t = time.perf_counter()
        while not starting.done() and time.perf_counter() - t < RUN_TIMEOUT_S:
            yield TICK_S
        late = starting.job
        t = time.perf_counter()
        while late is not None and not late.poll() and time.perf_counter() - t < 10.0:
            yield TICK_S
        check("cancel while starting: the run ends at once, the job started late is cancelled, nothing changed",
              pressed == {"FINISHED"} and OBS.ended == "CANCELLED" and OBS.job is None
              and (late is None or late.cancelled) and snapshot() == base and run_status.current() is None,
              f"cancel {pressed}, ended {OBS.ended}, job seen by the operator {OBS.job}, late job "
              f"{late.mode if late else None} cancelled {late.cancelled if late else None}; "
              f"differences {_diff(base, snapshot())}")
    yield 0.3

    # (3c) the bake of a long take runs in the window's timer, a slice per tick; Esc right after its first slice
    # (the new action half made) undoes it and changes nothing
    yield from _bake_in_slices(base)
    yield 0.3

    # (4) an unreadable audio file in modal mode
    bad = TMP / "not_audio.wav"
    bad.write_bytes(b"this is not a wav file" * 10)
    bpy.context.scene.sdt.audio_path = str(bad)
    base_bad = snapshot()
    out, _ = _invoke()
    check("bad audio: invoke returns RUNNING_MODAL (the file exists; the core rejects it)",
          out == {"RUNNING_MODAL"}, str(out))
    if out == {"RUNNING_MODAL"}:
        yield from _wait_for_end([])
    failed = snapshot()
    errors = [m for m in OBS.reports if m.startswith("generation failed:")]
    check("bad audio: the run ends with an error report", OBS.ended == "CANCELLED" and bool(errors),
          f"ended {OBS.ended}; error {errors[:1]}")
    check("bad audio: the scene is unchanged, status cleared",
          failed == base_bad and bool(OBS.status) and OBS.status[-1] is None, _diff(base_bad, failed))
    yield from _browser_and_character()


def _browser_and_character():
    """(5) Measure styles, modal in the window; Add > Armature > SDT character, and one undo that removes it."""
    from addon.ui import style_browser

    os.environ["SDT_CACHE_DIR"] = str(TMP / "cache")
    settings = bpy.context.scene.sdt
    settings.model_path = ""  # the shipped default model: 3,585 rows
    ticks = 0
    with _override():
        out = bpy.ops.sdt.measure_styles("INVOKE_DEFAULT", rows="1024,3526")
    start = time.perf_counter()
    while style_browser.measuring() is not None and time.perf_counter() - start < RUN_TIMEOUT_S:
        ticks += 1
        yield TICK_S
    for _ in range(4):  # the modal operator's timer sees the end
        yield TICK_S
    names = {row: style_browser.style_name(bpy.context, row) for row in (1024, 3526)}
    check("Measure styles runs in the background and names the rows", out == {"RUNNING_MODAL"} and ticks > 3
          and all(names.values()), f"{out}, {ticks} driver ticks while measuring, names {names}")
    settings.style_goto = 3526
    page = style_browser.current_page(bpy.context)
    check("the browser's page shows row 3526 with its thumbnail", 3526 in page.rows
          and style_browser.thumbnail(bpy.context, 3526) is not None, f"page {page.page + 1}: rows {page.rows}")
    before = {o.name for o in bpy.data.objects}
    bpy.context.scene.cursor.location = (0.5, 0.0, 0.0)
    with _override():
        out = bpy.ops.sdt.add_character("INVOKE_DEFAULT")
    added = {o.name for o in bpy.data.objects} - before
    check("Add > Armature > SDT character adds an armature and its body", out == {"FINISHED"} and len(added) == 2,
          f"{out}, added {sorted(added)}")
    yield 0.3
    with _override():
        bpy.ops.ed.undo()
    yield 0.3
    check("one undo removes the added character", {o.name for o in bpy.data.objects} == before,
          f"left {sorted({o.name for o in bpy.data.objects} - before)}")
    yield from _dropped_speech()


def _dropped_speech():
    """(6) A speech file dropped: the operator Blender 4.1+'s FileHandler runs with the file's path (3.4 has no drop
    for add-ons, so it is invoked as the handler would): Generate goes on modal, one take, one undo step for all."""
    from addon.bake import takes

    settings = bpy.context.scene.sdt
    settings.audio_path = numbers["long_clip"]  # the panel's file before the drop
    with _override():
        bpy.ops.ed.undo_push(message="SDT UI test: before the drop")
    yield 0.3
    before = [t.track.name for t in takes.find_takes(bpy.data.objects[ARMATURE])]
    OBS.reset()
    take_reports()
    with _override():
        out = bpy.ops.sdt.drop_speech("INVOKE_DEFAULT", filepath=numbers["clip"])
    check("a dropped speech file starts Generate in the window", out == {"FINISHED"}
          and run_status.current() is not None, f"{out}, run in progress: {run_status.current() is not None}")
    yield from _wait_for_end([])
    after = takes.find_takes(bpy.data.objects[ARMATURE])
    new = [t for t in after if t.track.name not in before]
    check("the dropped file's take: one new take from that file, the panel's audio is that file",
          OBS.ended == "FINISHED" and len(new) == 1 and Path(new[0].record.audio).samefile(numbers["clip"])
          and settings.audio_path == numbers["clip"], f"ended {OBS.ended}, new takes {[t.track.name for t in new]}, "
          f"audio {settings.audio_path}; {OBS.reports[-1:]}")
    yield 0.3
    with _override():
        bpy.ops.ed.undo()
    yield 0.3
    settings = bpy.context.scene.sdt
    left = [t.track.name for t in takes.find_takes(bpy.data.objects[ARMATURE])]
    check("one undo removes the dropped file's take and brings the panel's audio file back",
          left == before and settings.audio_path == numbers["long_clip"], f"takes {left}, audio {settings.audio_path}")


_STEPS = None


def _finish_and_quit() -> None:
    failed = sum(not r["ok"] for r in results)
    passed = len(results) - failed
    if not results:
        check("the driver ran", False)
        failed = 1
    numbers["total_s"] = round(time.perf_counter() - T0, 1)
    say(f"[ui-test] numbers: {json.dumps({k: v for k, v in numbers.items() if k != 'baseline'})}")
    summary = f"ui tests (Blender {bpy.app.version_string}, window): {passed} passed, {failed} failed"
    say(f"[ui-test] {summary}")
    if RESULT is not None:
        RESULT.write_text(json.dumps({"passed": passed, "failed": failed, "summary": summary, "checks": results,
                                      "numbers": numbers}, indent=1))
    shutil.rmtree(TMP, ignore_errors=True)
    bpy.ops.wm.quit_blender()


def _tick():
    global _STEPS
    try:
        if time.perf_counter() - T0 > WATCHDOG_S:
            check("finished within the watchdog", False, f"{WATCHDOG_S} s passed")
            raise StopIteration
        if _STEPS is None:
            _STEPS = steps()
        return next(_STEPS)
    except StopIteration:
        pass
    except Exception:
        check("driver raised no exception", False, traceback.format_exc())
    _finish_and_quit()
    return None


try:
    setup()
    _install_wrappers()
except Exception:
    check("setup", False, traceback.format_exc())
bpy.app.timers.register(_tick, first_interval=1.0, persistent=True)
