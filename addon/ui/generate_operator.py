"""``SDT_OT_generate_gestures``: audio -> take (core) -> lifted tracks -> one baked action on the armature.

Interactive: modal, with a 0.1 s timer polling the job (``core_link``), then baking the take a slice of steps per
tick (``take_bake``), so the progress redraws and Esc cancels at every stage, the bake included, changing nothing;
a finished take is one undo step. In background mode (``bpy.app.background``) it runs synchronously so scripts and
tests can call it.
"""

from __future__ import annotations

import json
import logging
import shutil
import tempfile
import time
from collections.abc import Callable, Generator
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import bpy

from .. import blender_compat
from ..bake import bridge, regenerate, takes
from ..bake.rig_access import armature_of
from ..core_link import launch
from ..core_link.core_path import ensure_importable
from ..core_link.errors import RunnerError
from ..core_link.job import Job, Progress
from ..core_link.starting import StartingJob
from ..errors import AddonError
from . import run_status, take_bake, take_sound
from .preferences import get_preferences
from .properties import GenerateSettings, get_scene_settings, lift_controls, template_choice

if TYPE_CHECKING:
    from rigs.rigmap import Detection
    from sdt_core.inference.template_choice import TemplateChoice
    from sdt_core.worker.protocol import GenerateRequest

log = logging.getLogger(__name__)
T = TypeVar("T")
BACKGROUND_TIMEOUT_S = 1800.0
# The worker restarts done/total at each stage ("loading model" 0/1, "generating" i/n, "lifting" 0/1): the part
# of the progress bar each stage fills, so the bar moves forward only (unknown stages hold it where it is).
# The bake runs in the window's timer as the last stage ("baking", take_bake.TakeBake.steps).
STAGE_SPANS = {"loading model": (0.0, 0.1), "generating": (0.1, 0.8), "lifting": (0.8, 0.85), "baking": (0.85, 1.0)}
BAKE_SLICE_S = 0.05  # bake steps run for about this long per timer tick, then the window redraws and reads Esc


_PATH_NAMES = {"in-process": "torch in Blender's Python", "numpy": "numpy engine in Blender's Python",
               "subprocess": "core Python", "subprocess (warm)": "core Python, warm worker"}


class SettingsError(AddonError):
    """A setting the user has to fix; the message says which."""


def _target_armature(context: bpy.types.Context, name: str) -> bpy.types.Object:
    settings = get_scene_settings(context.scene)
    if name:
        obj = bpy.data.objects.get(name)
        if obj is None:
            raise SettingsError(f"no object named {name!r}")
    else:
        obj = settings.armature or context.view_layer.objects.active
    if obj is None:
        raise SettingsError("no armature: select one (or the character's mesh), or pick it in the SDT panel")
    armature = armature_of(obj)
    if armature is None:
        raise SettingsError(f"{obj.name!r} is a {obj.type.lower()} with no armature (no Armature modifier, no "
                            "armature parent): select the character's armature or its mesh")
    return armature


def _audio(context: bpy.types.Context) -> tuple[str, str, int]:
    """The speech file, the source strip's name ("" for a file) and the take's start frame: the panel's start
    frame for a file, the frame where the strip plays its first sample for a strip."""
    settings = get_scene_settings(context.scene)
    if settings.audio_source == "STRIP":
        editor = context.scene.sequence_editor
        strips = blender_compat.sequencer_strips(context.scene) if editor is not None else []
        strip = next((s for s in strips if s.name == settings.sound_strip), None)
        if strip is None or getattr(strip, "sound", None) is None:
            raise SettingsError(f"no sound strip named {settings.sound_strip!r} in the sequencer")
        path, name, start = bpy.path.abspath(strip.sound.filepath), strip.name, take_sound.strip_start(
            context.scene, strip)
    else:
        if not settings.audio_path:
            raise SettingsError("no audio file: choose a speech recording in the SDT panel")
        path, name, start = bpy.path.abspath(settings.audio_path), "", settings.start_frame
    if not Path(path).is_file():
        raise SettingsError(f"audio file not found: {path}")
    return path, name, start


def _model(context: bpy.types.Context) -> str:
    settings = get_scene_settings(context.scene)
    prefs = get_preferences(context)
    model = settings.model_path or (prefs.default_model if prefs else "")
    if model:
        model = bpy.path.abspath(model)
        if not Path(model).is_file():
            raise SettingsError(f"model file not found: {model}")
    return model


def _template(settings, override: str) -> tuple[TemplateChoice, int | None]:
    """The template choice and seed: the panel's take, or ``override`` (the operator's template spec, any spec of
    ``sdt_core.inference.template_choice``, parsed here once) when given."""
    if not override:
        return template_choice(settings), settings.seed if settings.take_mode == "RANDOM" else None
    from sdt_core.errors import TemplateError
    from sdt_core.inference.template_choice import TemplateChoice

    try:
        choice = TemplateChoice.parse(override)
    except TemplateError as exc:
        raise SettingsError(str(exc)) from exc
    if choice.kind == "vector" and not Path(bpy.path.abspath(choice.vector_path)).is_file():
        raise SettingsError(f"template vector file not found: {choice.vector_path}")
    return choice, settings.seed if choice.kind in ("random", "normal", "drift") else None


def collect_settings(context: bpy.types.Context, armature_name: str = "", template: str = "",
                     take: takes.Take | None = None) -> tuple[GenerateSettings, Detection]:
    """Check the scene and build the settings plus the rig map; raises SettingsError / BridgeError for the user.

    With a ``take`` (regenerating a range of it), the speech and the start frame are the take's own."""
    obj = _target_armature(context, armature_name)
    settings = get_scene_settings(context.scene)
    ensure_importable()
    from rigs.rigmap import RigMapError

    try:
        rigmap = bridge.resolve_rigmap(obj, settings.rigmap_mode, settings.rigmap_builtin, settings.rigmap_file)
    except RigMapError as exc:
        raise SettingsError(str(exc)) from exc
    if not rigmap.ok:
        raise SettingsError(f"armature {obj.name!r} lacks required bones for: {', '.join(rigmap.missing_required)}"
                            f" (rig map {rigmap.name!r})")
    if take is None:
        audio, strip_name, start_frame = _audio(context)
    else:
        audio, strip_name, start_frame = take.record.audio, take.record.sound_strip, take.record.start_frame
        if not Path(audio).is_file():
            raise SettingsError(f"the take's speech file is gone: {audio}")
    anim = obj.animation_data
    if anim is not None and anim.use_tweak_mode:
        raise SettingsError(f"{obj.name!r} is in NLA tweak mode: leave it (Tab in the NLA editor) to add a take")
    choice, seed = _template(settings, template)
    prefs = get_preferences(context)
    render = context.scene.render
    gen = GenerateSettings(audio=audio, add_sound=not strip_name and take is None, armature=obj.name,
                           model=_model(context),
                           template=choice, seed=seed,
                           strength=settings.strength, controls=lift_controls(settings),
                           reduce_rotation_deg=settings.reduce_rotation if settings.reduce_keys else 0.0,
                           reduce_location=settings.reduce_location,
                           smoothing=settings.smoothing, arm_mode=settings.arm_mode.lower(), start_frame=start_frame,
                           fps=render.fps / render.fps_base,
                           action_name=settings.action_name,
                           python=prefs.core_python if prefs else "", sound_strip=strip_name,
                           blend_type=settings.layer_blend, fit_frame_range=settings.fit_frame_range,
                           sync_audio=settings.sync_audio)
    return gen, rigmap


def finish_range(settings: GenerateSettings, rigmap: Any, take_path: str, take: takes.Take, first: int,
                 last: int, crossfade: int) -> regenerate.RangeBlend:
    """Bake the new take into a temporary action and blend it into ``take`` on ``first..last`` with ``crossfade``
    frames each side; the armature's active action is put back and the temporary action removed, whatever happens."""
    from sdt_core.formats.take_file import load_take
    from sdt_core.lifting import load_lifted
    from sdt_core.worker.protocol import lifted_path

    lifted = load_lifted(lifted_path(take_path))
    if lifted.num_frames != take.record.frames:
        raise RunnerError(f"the new take has {lifted.num_frames} frames, the take {take.record.frames}: was the "
                          f"speech file {take.record.audio} changed?")
    obj = bpy.data.objects[settings.armature]
    previous = obj.animation_data.action if obj.animation_data else None
    had_fake_user = previous.use_fake_user if previous is not None else False
    action, _report = bridge.bake_lifted(obj, rigmap, lifted, start_frame=take.record.start_frame,
                                         action_name="sdt regenerate")
    try:
        if previous is not None:
            blender_compat.assign_action(obj, previous)
            previous.use_fake_user = had_fake_user
        else:
            obj.animation_data.action = None
        start = take.record.start_frame
        blend = regenerate.blend_range(take.strip.action, action, (start, start + take.record.frames - 1), first,
                                       last, crossfade)
        record = json.loads(take.strip.action[takes.TAKE_KEY])
        record.setdefault("regenerated", []).append(
            {"frames": [first, last], "crossfade": crossfade, "template": load_take(take_path).template_info})
        take.strip.action[takes.TAKE_KEY] = json.dumps(record)
    finally:
        blender_compat.remove_action(action)
    return blend


def start_bake(context: bpy.types.Context, settings: GenerateSettings, rigmap: Detection,
               take_path: str) -> take_bake.TakeBake:
    """The hand-over from the core: the take's bake, ready to run (nothing in the scene changed yet)."""
    return take_bake.TakeBake(context, settings, rigmap, take_path)


def _request(settings: GenerateSettings, rig: dict, work_dir: Path) -> GenerateRequest:
    from sdt_core.worker.protocol import GenerateRequest

    return GenerateRequest(audio=settings.audio, output=str(work_dir / "take.npz"), model=settings.model,
                           template=settings.template, seed=settings.seed, rig=rig, fps=settings.fps,
                           smoothing=settings.smoothing, strength=settings.strength, arm_mode=settings.arm_mode,
                           controls=settings.controls)


def _copy_atomic(source: Path, target: Path) -> Path:
    """Copy ``source`` to ``target`` without ever leaving half a file there (``formats.atomic.atomic_write``)."""
    from sdt_core.formats.atomic import atomic_write

    with source.open("rb") as f:
        return atomic_write(target, lambda out: shutil.copyfileobj(f, out))


def _keep_for_preview(context: bpy.types.Context, name: str, audio: str, take: Path | str | None) -> None:
    """Make the baked take and its speech the 2-D preview's (``preview_operator``): the take saved where the user
    asked, else a copy of the temporary one kept for the session. A failure to copy only warns: the bake stands."""
    from .preview_operator import keep_take

    if take is None:
        return
    try:
        kept = take if isinstance(take, Path) else keep_take(take, name)
    except OSError as exc:
        log.warning("the take was baked but not kept for the 2-D preview: %s", exc)
        return
    settings = get_scene_settings(context.scene)
    settings.preview_take, settings.preview_audio = str(kept), audio


class SDT_OT_generate_gestures(bpy.types.Operator):
    """Generate gestures from the speech audio and bake them onto the armature as a new take on the NLA"""

    bl_idname = "sdt.generate_gestures"
    bl_label = "Generate from audio"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012 (Blender reads it as a plain class attribute)

    armature: bpy.props.StringProperty(
        name="Armature", default="", options={"HIDDEN", "SKIP_SAVE"},
        description="Name of the armature object; empty: the panel's armature, then the active object")
    save_take: bpy.props.StringProperty(
        name="Save take", default="", options={"HIDDEN", "SKIP_SAVE"}, subtype="FILE_PATH",
        description="Also keep the generated take (2-D keypoints, docs/take_format.md) at this .npz path")
    template: bpy.props.StringProperty(
        name="Template", default="", options={"HIDDEN", "SKIP_SAVE"},
        description="A template spec instead of the panel's take, for scripts and the batch: random, row:I, "
                    "blend:I:J:W, vector:FILE or normal (random and normal use the panel's seed)")
    regenerate: bpy.props.StringProperty(
        name="Regenerate take", default="", options={"HIDDEN", "SKIP_SAVE"},
        description="The NLA track of a take whose frames range_first..range_last are made again (with the "
                    "panel's take settings) and crossfaded into the take; empty: a new take")
    range_first: bpy.props.IntProperty(name="First frame", default=1, options={"HIDDEN", "SKIP_SAVE"})
    range_last: bpy.props.IntProperty(name="Last frame", default=1, options={"HIDDEN", "SKIP_SAVE"})
    crossfade: bpy.props.IntProperty(name="Crossfade", default=6, min=0, options={"HIDDEN", "SKIP_SAVE"})

    _timer = None
    _job: Job | None = None
    _starting: StartingJob | None = None  # the job's start, off the main thread (interactive runs)
    _work_dir: Path | None = None
    _saved: Path | None = None  # the take saved where ``save_take`` asked
    _bake: take_bake.TakeBake | None = None  # the bake in progress (interactive runs)
    _bake_steps: Generator[float, None, None] | None = None  # its steps, driven a slice per timer tick
    _fraction = 0.0
    _take: takes.Take | None = None  # the take a range of which is regenerated (``regenerate``)

    @classmethod
    def poll(cls, _context: bpy.types.Context) -> bool:
        return run_status.current() is None  # one run at a time

    def _prepare(self, context: bpy.types.Context) -> bool:
        """Check the settings and start the job: here in background mode, in a thread in the window (choosing the
        path may take seconds the first time: importing torch, or checking the core Python)."""
        try:
            self._take = self._regenerated_take(context)
            self._settings, self._rigmap = collect_settings(context, self.armature, self.template, self._take)
            obj = bpy.data.objects[self._settings.armature]
            rig = bridge.measure_rig(obj, self._rigmap).to_dict()
        except (SettingsError, bridge.BridgeError) as exc:
            self.report({"ERROR"}, str(exc))
            return False
        except Exception as exc:  # a rig the lifting rejects (KeypointError: degenerate arms, head below neck)
            from sdt_core.errors import SdtError

            if not isinstance(exc, SdtError):
                raise
            self.report({"ERROR"}, f"cannot measure the rig: {exc}")
            return False
        work_dir = self._work_dir = Path(tempfile.mkdtemp(prefix="sdt_gestures_"))
        request, python = _request(self._settings, rig, work_dir), self._settings.python
        if not bpy.app.background:
            self._starting = StartingJob(lambda: launch.start(request, work_dir, python))
            return True
        try:
            self._job = launch.start(request, work_dir, python)
        except RunnerError as exc:
            self._cleanup_files()
            self.report({"ERROR"}, str(exc))
            return False
        return True

    def _regenerated_take(self, context: bpy.types.Context) -> takes.Take | None:
        """The take named by ``regenerate`` with its range checked, or None for a new take."""
        if not self.regenerate:
            return None
        obj = _target_armature(context, self.armature)
        take = next((t for t in takes.find_takes(obj) if t.track.name == self.regenerate), None)
        if take is None:
            raise SettingsError(f"{obj.name!r} has no take on an NLA track named {self.regenerate!r}")
        first, last = take.record.start_frame, take.record.start_frame + take.record.frames - 1
        if not first <= self.range_first <= self.range_last <= last:
            raise SettingsError(f"the range {self.range_first}..{self.range_last} is not inside the take "
                                f"{take.track.name!r} ({first}..{last})")
        return take

    def _cleanup_files(self) -> None:
        if self._work_dir is not None:
            shutil.rmtree(self._work_dir, ignore_errors=True)
            self._work_dir = None

    def _result(self) -> str | None:
        """The finished job's take, saved where ``save_take`` asks; None (reported, files removed) when the job
        failed or the take cannot be saved."""
        job = self._job
        if job is None:
            raise RunnerError("the generation has not started")
        if job.error is not None or job.result is None:
            self.report({"ERROR"}, f"generation failed: {job.error}")
            self._cleanup_files()
            return None
        self._saved = None
        if self.save_take:
            try:
                self._saved = _copy_atomic(Path(job.result), Path(bpy.path.abspath(self.save_take)))
            except OSError as exc:
                self.report({"ERROR"}, f"cannot save the take to {self.save_take}: {exc}")
                self._cleanup_files()
                return None
        return job.result

    def _begin_bake(self, context: bpy.types.Context) -> take_bake.TakeBake | None:
        """The finished job's bake, ready to step; None (reported, files removed) when there is nothing to bake."""
        result = self._result()
        if result is None:
            return None
        return self._guard(lambda: start_bake(context, self._settings, self._rigmap, result))

    def _guard(self, work: Callable[[], T]) -> T | None:
        """``work()``, with a bridge or core error reported (None returned) and the saved take and files removed;
        other errors (bugs) propagate after the same cleaning."""
        try:
            return work()
        except BaseException as exc:
            if self._saved is not None:  # a failed run leaves no take behind either
                self._saved.unlink(missing_ok=True)
            self._cleanup_files()
            from sdt_core.errors import SdtError

            if not isinstance(exc, (bridge.BridgeError, SdtError)):
                raise
            self.report({"ERROR"}, str(exc))
            return None

    def _finished(self, context: bpy.types.Context, bake: take_bake.TakeBake) -> set[str]:
        """The take is placed: keep it for the preview, report what was done, remove the job's files."""
        job = self._job
        action, placed = bake.action, bake.placed
        if job is None or action is None or placed is None:
            raise RunnerError("the take was not placed")
        _keep_for_preview(context, action.name, self._settings.audio, self._saved or job.result)
        self._cleanup_files()
        record = json.loads(action["sdt_bake"]) if "sdt_bake" in action else {}
        for warning in [*record.get("warnings", ()), *placed.warnings]:
            self.report({"WARNING"}, warning)
        path = _PATH_NAMES.get(job.mode, job.mode)
        synced = "; playback set to Sync to Audio with scrubbing" if placed.synced else ""
        if "key_reduction" in record:
            kr = record["key_reduction"]
            synced += (f"; keys {kr['keys_before']} -> {kr['keys_after']} (largest error "
                       f"{kr['max_rotation_error_deg']:.3f} deg, {kr['max_location_error']:.4f} of a bone)")
        self.report({"INFO"}, f"baked {action.name!r} onto {self._settings.armature!r} on NLA track "
                              f"{placed.track.name!r} ({path}){synced}{placed.pushed_down_note()}")
        return {"FINISHED"}

    def _complete(self, context: bpy.types.Context) -> set[str]:
        """The whole bake at once (background mode), or a range regenerated into its take (any mode)."""
        if self._take is not None:
            result = self._result()
            try:
                return self._complete_range(result) if result is not None else {"CANCELLED"}
            finally:
                self._cleanup_files()
        bake = self._begin_bake(context)
        if bake is None or self._guard(bake.run) is None:
            return {"CANCELLED"}
        return self._finished(context, bake)

    def _complete_range(self, result: str) -> set[str]:
        """Blend the regenerated frames into the take (``regenerate``) and say what changed."""
        take = self._take
        if take is None:
            raise RunnerError("no take to regenerate")
        try:
            blend = finish_range(self._settings, self._rigmap, result, take, self.range_first, self.range_last,
                                 self.crossfade)
        except Exception as exc:
            from sdt_core.errors import SdtError

            if not isinstance(exc, bridge.BridgeError | SdtError):
                raise
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"regenerated frames {self.range_first}..{self.range_last} of {take.track.name!r} "
                              f"with a {self.crossfade}-frame crossfade: {blend.curves} curves rewritten on frames "
                              f"{blend.first}..{blend.last}, the rest of the take unchanged")
        return {"FINISHED"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        if not bpy.app.background:
            return self.invoke(context, None)
        try:
            if not self._prepare(context) or self._job is None:
                return {"CANCELLED"}
            try:
                self._job.wait(timeout=BACKGROUND_TIMEOUT_S)
            except RunnerError as exc:
                self._cleanup_files()
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
            return self._complete(context)
        except KeyboardInterrupt as exc:  # Ctrl-C, or the batch's SIGINT/SIGTERM (batch_signals.Interrupted)
            self._stop_job()  # no traceback: Blender would print one for an exception leaving the operator
            self.report({"ERROR"}, f"interrupted ({exc or 'SIGINT'})")
            return {"CANCELLED"}

    def _stop_job(self) -> None:
        """Stop the work and wait (a few seconds at most) until it has ended, then remove its files."""
        job = self._job
        if job is not None and not job.finished:
            job.cancel()
            try:
                job.wait(timeout=10)
            except RunnerError:
                log.warning("the core did not stop within 10 s of being cancelled")
        self._cleanup_files()

    def invoke(self, context: bpy.types.Context, _event) -> set[str]:
        if bpy.app.background:
            return self.execute(context)
        if not self._prepare(context):
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, blender_compat.progress_scale())
        wm.modal_handler_add(self)
        run_status.begin()
        self._status(context, "SDT: starting")
        return {"RUNNING_MODAL"}

    def _status(self, context: bpy.types.Context, text: str | None) -> None:
        if context.area is not None:
            context.area.header_text_set(text)
        if hasattr(context.workspace, "status_text_set"):
            context.workspace.status_text_set(text)

    def _end_modal(self, context: bpy.types.Context) -> None:
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        self._status(context, None)
        run_status.end(context)

    def _progress_value(self, progress: Progress) -> int:
        """The bar's value for the job's progress: the stage's span of the bar, never lower than before."""
        low, high = STAGE_SPANS.get(progress.stage, (self._fraction, self._fraction))
        self._fraction = max(self._fraction, low + (high - low) * progress.fraction)
        return int(self._fraction * (blender_compat.progress_scale() - 1))

    def _show(self, context: bpy.types.Context, progress: Progress) -> None:
        """The progress in the window's bar, the panel (stage name and bar) and the header."""
        context.window_manager.progress_update(self._progress_value(progress))
        run_status.update(context, progress.stage, progress.done, progress.total, self._fraction)
        self._status(context, f"SDT: {progress.stage} {progress.done}/{progress.total} (Esc cancels)")

    def _cancel(self, context: bpy.types.Context) -> set[str]:
        """Esc or the panel's Cancel: stop the start, the job or the bake, whichever runs; the bake's changes so
        far are undone (``TakeBake.cancel``), so nothing was changed."""
        if self._bake is not None:
            if self._bake_steps is not None:  # closed now, not when collected: it leaves the meshes hidden mid-step
                self._bake_steps.close()
            self._bake.cancel()
            if self._saved is not None:
                self._saved.unlink(missing_ok=True)
        elif self._job is not None:
            self._job.cancel()
        elif self._starting is not None:
            self._starting.cancel()
        self._end_modal(context)
        self._cleanup_files()
        self.report({"WARNING"}, "gesture generation cancelled; nothing was changed")
        return {"CANCELLED"}

    def _bake_slice(self, context: bpy.types.Context) -> set[str]:
        """Bake for about :data:`BAKE_SLICE_S`, show the progress; at the end, the take placed and reported."""
        bake, steps = self._bake, self._bake_steps
        if bake is None or steps is None:
            raise RunnerError("no bake in progress")
        end = time.perf_counter() + BAKE_SLICE_S
        fraction = 0.0

        def advance() -> str:
            """Steps until the next one, as long as the longest so far, would end past the slice (one at least):
            a call lasts about the slice or one step, whichever is longer, not the two added."""
            nonlocal fraction
            longest: float | None = None  # the longest step of this slice; None before the first
            while True:
                now = time.perf_counter()
                if longest is not None and now + longest > end:
                    return "more"
                step = next(steps, None)
                if step is None:
                    return "done"
                fraction = step
                longest = max(longest or 0.0, time.perf_counter() - now)

        state = self._guard(advance)
        if state == "more":
            self._show(context, Progress("baking", round(100 * fraction), 100))
            return {"RUNNING_MODAL"}
        self._end_modal(context)
        return self._finished(context, bake) if state == "done" else {"CANCELLED"}

    def modal(self, context: bpy.types.Context, event) -> set[str]:
        try:
            return self._modal(context, event)
        except BaseException:
            self._end_modal(context)  # a bug: the panel must not keep showing a run that is gone
            self._cleanup_files()
            raise

    def _modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if event.type == "ESC" or run_status.cancel_requested():
            return self._cancel(context)
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        job = self._job
        if job is None:
            starting = self._starting
            if starting is not None and not starting.done():
                self._show(context, Progress("starting", 0, 1))
                return {"RUNNING_MODAL"}
            job = self._job = starting.job if starting is not None else None
            if job is None:
                self._end_modal(context)
                self._cleanup_files()
                self.report({"ERROR"}, (starting.error if starting else None) or "the core did not start")
                return {"CANCELLED"}
        if self._bake_steps is not None:
            return self._bake_slice(context)
        if not job.poll():
            self._show(context, job.progress)
            return {"RUNNING_MODAL"}
        if self._take is not None:  # a range regenerated: blended into its take at once
            self._end_modal(context)
            return self._complete(context)
        self._bake = self._begin_bake(context)
        if self._bake is None:
            self._end_modal(context)
            return {"CANCELLED"}
        self._bake_steps = self._bake.steps()
        self._show(context, Progress("baking", 0, 100))
        return {"RUNNING_MODAL"}
