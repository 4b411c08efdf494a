"""``SDT_OT_preview_2d``: the current take as a 2-D video with its speech (``sdt preview``), and its sub-panel.

Generate keeps each take it bakes (:func:`keep_take`, in Blender's session folder, removed when Blender quits) and
makes it the panel's preview take; the button writes the skeleton or the photo-warp video of that take into the
panel's folder (default: the system's temporary folder), never over a file, says where, and opens it with the
system's player when asked. The video is written by the core (``sdt_core.render.preview``, PyAV and OpenCV): here
when Blender's Python has them, else in the core's Python (``core_link.launch.start_preview``). Like Generate it is
modal with a progress bar (Esc cancels) and synchronous in background mode.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import bpy

from .. import blender_compat
from ..core_link import launch
from ..core_link.errors import RunnerError
from ..core_link.job import Job
from ..errors import AddonError
from .panel_base import GenerateSubPanel
from .preferences import get_preferences
from .properties import get_scene_settings

if TYPE_CHECKING:
    from sdt_core.worker.protocol import PreviewRequest

    from .properties import SDT_SceneSettings

BACKGROUND_TIMEOUT_S = 1800.0
FOLDER = "sdt_previews"  # in the system's temporary folder: the videos' default place


def video_folder(settings: SDT_SceneSettings) -> Path:
    """Where the videos go: the panel's folder, else ``sdt_previews`` in the system's temporary folder."""
    return Path(bpy.path.abspath(settings.preview_folder)) if settings.preview_folder else \
        Path(tempfile.gettempdir()) / FOLDER


def unique_path(folder: Path, stem: str, suffix: str) -> Path:
    """``folder/stem suffix``, or ``stem 2``, ``stem 3``... : a name no file has yet (nothing is overwritten)."""
    safe = "".join(c if c.isalnum() or c in " ._-" else "_" for c in stem).strip() or "take"
    path, n = folder / f"{safe}{suffix}", 1
    while path.exists():
        n += 1
        path = folder / f"{safe} {n}{suffix}"
    return path


def keep_take(take: str | Path, name: str) -> Path:
    """Copy a generated take (the operator's temporary file) into Blender's session folder as ``name.take.npz``
    (Blender removes the folder when it quits; a user who wants the take keeps it with Generate's save_take)."""
    from sdt_core.formats.atomic import atomic_write

    folder = Path(bpy.app.tempdir or tempfile.gettempdir()) / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    with Path(take).open("rb") as f:
        return atomic_write(unique_path(folder, name, ".take.npz"), lambda out: shutil.copyfileobj(f, out))


class PreviewSettingsError(AddonError):
    """A setting of the preview the user has to fix; the message says which."""


def _existing(path: str, what: str) -> str:
    full = bpy.path.abspath(path) if path else ""
    if full and not Path(full).is_file():
        raise PreviewSettingsError(f"{what} not found: {full}")
    return full


def preview_request(context: bpy.types.Context, output: str = "") -> PreviewRequest:
    """The panel's preview as a ``PreviewRequest``: the video at ``output`` (the batch's), else a new name in the
    panel's folder."""
    from sdt_core.worker.protocol import PreviewRequest

    settings = get_scene_settings(context.scene)
    if not settings.preview_take:
        raise PreviewSettingsError("no take to preview: press Generate first, or choose a take file")
    take = _existing(settings.preview_take, "take file")
    audio = _existing(settings.preview_audio, "speech file")
    renderer = "warp" if settings.preview_renderer == "WARP" else "skeleton"
    source = keypoints = weights = ""
    if renderer == "warp":
        if not settings.preview_photo:
            raise PreviewSettingsError("'Photo' draws a photo of a person: choose the photo in the 2-D preview panel")
        source = _existing(settings.preview_photo, "photo")
        keypoints = _existing(settings.preview_photo_keypoints, "photo keypoints file")
        weights = _existing(settings.preview_weights, "renderer file")
    stem = Path(take).name.removesuffix(".npz").removesuffix(".take")
    if not output:
        folder = video_folder(settings)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise PreviewSettingsError(f"cannot make the preview folder {folder}: {exc}") from exc
        output = str(unique_path(folder, f"{stem} {renderer}", ".mp4"))
    return PreviewRequest(take=take, output=bpy.path.abspath(output), audio=audio, renderer=renderer, source=source,
                          source_keypoints=keypoints, weights=weights)


class SDT_OT_preview_2d(bpy.types.Operator):
    """Write the current take as a 2-D video with its speech (skeleton, or a photo moved by the take)"""

    bl_idname = "sdt.preview_2d"
    bl_label = "2-D preview"

    output: bpy.props.StringProperty(
        name="Output", default="", options={"HIDDEN", "SKIP_SAVE"}, subtype="FILE_PATH",
        description="Write the video here (.mp4, replaced whole) instead of a new name in the panel's folder: for "
                    "scripts and the batch")

    _timer = None
    _job: Job | None = None
    _work_dir: Path | None = None

    @property
    def job(self) -> Job:
        """The running job (set by ``_start``)."""
        if self._job is None:
            raise RunnerError("the 2-D preview has not started")
        return self._job

    def _start(self, context: bpy.types.Context) -> bool:
        try:
            request = preview_request(context, self.output)
        except PreviewSettingsError as exc:
            self.report({"ERROR"}, str(exc))
            return False
        prefs = get_preferences(context)
        self._work_dir = Path(tempfile.mkdtemp(prefix="sdt_preview_"))
        try:
            self._job = launch.start_preview(request, self._work_dir, prefs.core_python if prefs else "")
        except RunnerError as exc:
            self._cleanup()
            self.report({"ERROR"}, str(exc))
            return False
        return True

    def _cleanup(self) -> None:
        if self._work_dir is not None:
            shutil.rmtree(self._work_dir, ignore_errors=True)
            self._work_dir = None

    def _complete(self, context: bpy.types.Context) -> set[str]:
        job = self.job
        self._cleanup()
        if job.error is not None or job.result is None:
            self.report({"ERROR"}, f"2-D preview failed: {job.error}")
            return {"CANCELLED"}
        settings = get_scene_settings(context.scene)
        settings.preview_video = job.result
        self.report({"INFO"}, f"2-D preview written to {job.result}")
        if settings.preview_open and not bpy.app.background:
            bpy.ops.wm.path_open(filepath=job.result)
        return {"FINISHED"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        if not bpy.app.background:
            return self.invoke(context, None)
        if not self._start(context):
            return {"CANCELLED"}
        try:
            self.job.wait(timeout=BACKGROUND_TIMEOUT_S)
        except RunnerError as exc:
            self._cleanup()
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return self._complete(context)

    def invoke(self, context: bpy.types.Context, _event: bpy.types.Event | None) -> set[str]:
        if bpy.app.background:
            return self.execute(context)
        if not self._start(context):
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, blender_compat.progress_scale())
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end_modal(self, context: bpy.types.Context) -> None:
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.area is not None:
            context.area.header_text_set(None)

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if event.type == "ESC":
            self.job.cancel()
            self._end_modal(context)
            self._cleanup()
            self.report({"WARNING"}, "2-D preview cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not self.job.poll():
            progress = self.job.progress
            context.window_manager.progress_update(int(progress.fraction * (blender_compat.progress_scale() - 1)))
            if context.area is not None:
                context.area.header_text_set(f"SDT: 2-D preview {progress.done}/{progress.total} (Esc cancels)")
            return {"RUNNING_MODAL"}
        self._end_modal(context)
        return self._complete(context)


class SDT_OT_open_preview(bpy.types.Operator):
    """Open the last 2-D preview with the system's video player"""

    bl_idname = "sdt.open_preview"
    bl_label = "Open preview"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        video = get_scene_settings(context.scene).preview_video
        return bool(video) and Path(video).is_file()

    def execute(self, context: bpy.types.Context) -> set[str]:
        return bpy.ops.wm.path_open(filepath=get_scene_settings(context.scene).preview_video)


class SDT_PT_preview(GenerateSubPanel, bpy.types.Panel):
    bl_label = "2-D preview"
    bl_idname = "SDT_PT_preview"
    bl_options = {"DEFAULT_CLOSED"}  # noqa: RUF012 (Blender reads it as a plain class attribute)

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = get_scene_settings(context.scene)
        layout.prop(settings, "preview_take")
        layout.prop(settings, "preview_audio")
        row = layout.row()
        row.use_property_split = False
        row.prop(settings, "preview_renderer", expand=True)
        if settings.preview_renderer == "WARP":
            layout.prop(settings, "preview_photo")
            layout.prop(settings, "preview_photo_keypoints")
            layout.prop(settings, "preview_weights")
        layout.prop(settings, "preview_folder")
        layout.prop(settings, "preview_open")
        row = layout.row(align=True)
        row.operator("sdt.preview_2d", icon="FILE_MOVIE")
        row.operator("sdt.open_preview", text="", icon="PLAY")
        if settings.preview_video:
            layout.label(text=Path(settings.preview_video).name, icon="FILE_MOVIE")
