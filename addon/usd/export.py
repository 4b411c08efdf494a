"""USD export of an animated character: our UsdSkel writer (any Blender) or Blender's own exporter (4.1+).

``export_usd`` is what the panel's operator and the batch call. The **SDT writer** reads the armature, its skinned
meshes and the evaluated animation (``skel_extract``) and writes them with ``sdt_core.usdskel`` (usd-core): in this
Python when it has ``pxr`` (bpy 5.0 in the project's environment, Blender 4+), otherwise in the core's Python
(Blender 3.4 has no USD at all). **Blender's exporter** (``wm.usd_export``, armatures since 4.1) is offered as well.
Both write to a temporary file beside the target and rename it, so a failed export never leaves half a file and
never touches an existing one.
"""

from __future__ import annotations

import filecmp
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import bpy

from .. import blender_compat
from ..core_link import launch
from ..core_link.errors import RunnerError
from ..errors import AddonError
from . import skel_extract

WRITERS = ("SDT", "BLENDER")
USD_SUFFIXES = (".usd", ".usda", ".usdc")


class UsdExportError(AddonError):
    """The export could not be made; the message says why (nothing was written)."""


def blender_exporter_available() -> bool:
    """Blender's own USD exporter writes armatures and their animation from 4.1 on (3.4 has no exporter)."""
    return bpy.app.version >= (4, 1, 0) and blender_compat.has_operator("wm", "usd_export")


@dataclass(frozen=True)
class ExportResult:
    path: str
    writer: str
    frame_start: int
    frame_end: int
    joints: int
    meshes: int
    audio: str | None


def action_range(obj: bpy.types.Object) -> tuple[int, int]:
    """The frames of the armature's animation: its active action and the strips of its NLA tracks that play (the
    takes among them), together; else the scene's range."""
    anim = obj.animation_data
    action = anim.action if anim else None
    tracks = list(anim.nla_tracks) if anim else []
    playing = [t for t in tracks if t.is_solo] or [t for t in tracks if not t.mute]
    ranges = [(s.frame_start, s.frame_end) for t in playing for s in t.strips if not s.mute]
    if action is not None:
        ranges.append(tuple(action.frame_range))
    if ranges:
        return round(min(r[0] for r in ranges)), round(max(r[1] for r in ranges))
    scene = bpy.context.scene
    return scene.frame_start, scene.frame_end


def _check_target(path: Path) -> None:
    if path.suffix.lower() not in USD_SUFFIXES:
        raise UsdExportError(f"{path}: a USD file must end in {', '.join(USD_SUFFIXES)}")
    if path.is_dir():
        raise UsdExportError(f"{path} is a folder")


def bundle_audio(audio: str, folder: Path) -> str:
    """Copy ``audio`` into ``folder`` (atomically; an existing different file of that name is never replaced) so
    the USD file and its sound travel together; returns the copy's path."""
    source = Path(audio).resolve()
    target = folder / source.name
    n = 1
    while target.exists():
        if target.resolve() == source or filecmp.cmp(source, target, shallow=False):
            return str(target)
        target = folder / f"{source.stem}_{n}{source.suffix}"
        n += 1
    from sdt_core.formats.atomic import atomic_write

    with source.open("rb") as f:
        return str(atomic_write(target, lambda out: shutil.copyfileobj(f, out)))


def _blender_export(obj: bpy.types.Object, path: Path, frame_start: int, frame_end: int) -> None:
    """Blender's exporter over the range, selected objects only (the armature and its meshes); state restored."""
    scene = bpy.context.scene
    view_layer = bpy.context.view_layer
    keep = {obj, *skel_extract.skinned_meshes(obj)}
    selection = [o for o in view_layer.objects if o.select_get()]
    active = view_layer.objects.active
    frame_range = (scene.frame_start, scene.frame_end)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        for o in view_layer.objects:
            o.select_set(o in keep)
        view_layer.objects.active = obj
        scene.frame_start, scene.frame_end = frame_start, frame_end
        result = bpy.ops.wm.usd_export(filepath=str(tmp), export_animation=True, export_armatures=True,
                                       selected_objects_only=True)
        if result != {"FINISHED"} or not tmp.is_file():
            raise UsdExportError(f"Blender's USD exporter returned {result}")
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
        scene.frame_start, scene.frame_end = frame_range
        for o in view_layer.objects:
            o.select_set(o in selection)
        view_layer.objects.active = active


def export_usd(obj: bpy.types.Object, filepath: str | Path, *, writer: str = "SDT",
               frame_range: tuple[int, int] | None = None, audio: tuple[str, int] | None = None,
               include_audio: bool = True, copy_audio: bool = False, python: str = "",
               progress: Callable[[int, int], None] | None = None) -> ExportResult:
    """Export the armature ``obj`` (its skinned meshes and animation over ``frame_range``) to ``filepath``.

    ``audio`` is (file, start frame); by default the sequencer's sound strip over the range is referenced (by a
    path relative to the USD file), or, with ``copy_audio``, a copy of it beside the USD file.
    ``progress(done, total)`` follows the frames sampled (the SDT writer).
    """
    if obj is None or obj.type != "ARMATURE":
        raise UsdExportError("select the character's armature to export")
    if writer not in WRITERS:
        raise UsdExportError(f"unknown USD writer {writer!r}; choose one of {', '.join(WRITERS)}")
    path = Path(bpy.path.abspath(str(filepath))).resolve()
    _check_target(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    start, end = frame_range if frame_range is not None else action_range(obj)
    if end < start:
        raise UsdExportError(f"empty frame range {start}..{end}")
    if include_audio and audio is None:
        audio = skel_extract.scene_sound(bpy.context.scene, start, end)
    if not include_audio:
        audio = None
    if audio is not None and not Path(audio[0]).is_file():
        raise UsdExportError(f"the audio file {audio[0]} does not exist")
    if audio is not None and copy_audio and writer == "SDT":
        audio = (bundle_audio(audio[0], path.parent), audio[1])
    if writer == "BLENDER":
        if not blender_exporter_available():
            raise UsdExportError(f"Blender {bpy.app.version_string} cannot export armatures to USD (4.1+ can); "
                                 "use the SDT writer")
        _blender_export(obj, path, start, end)
        return ExportResult(str(path), writer, start, end, len(obj.data.bones),
                            len(skel_extract.skinned_meshes(obj)), None)
    try:
        scene = skel_extract.extract_scene(obj, start, end, audio_path=audio[0] if audio else None,
                                           audio_start_frame=audio[1] if audio else start, progress=progress)
    except skel_extract.ExtractError as exc:
        raise UsdExportError(str(exc)) from exc
    except Exception as exc:  # SkelScene.validate: a rig the format cannot hold (NaN, bad weights)
        from sdt_core.errors import SdtError

        if not isinstance(exc, SdtError):
            raise
        raise UsdExportError(f"cannot export {obj.name!r}: {exc}") from exc
    work_dir = Path(tempfile.mkdtemp(prefix="sdt_usd_"))
    try:
        written = launch.write_usd(scene, path, work_dir, python)
    except RunnerError as exc:
        raise UsdExportError(str(exc)) from exc
    finally:
        shutil.rmtree(work_dir, ignore_errors=True)
    return ExportResult(str(written), writer, start, end, len(scene.joint_names), len(scene.meshes),
                        scene.audio_path)
