"""Write a :class:`SkelScene` as a UsdSkel file (``.usd``, ``.usda`` or ``.usdc``) with usd-core's ``pxr``.

Layout (docs/usd_export.md)::

    /<Name>                      SkelRoot, the armature's world matrix as one transform op; the default prim
        Skeleton                 Skeleton: joints, jointNames (Blender's), bindTransforms, restTransforms
            <Action>             SkelAnimation: translations, rotations, scales, one sample per frame
        <Mesh> ...               Mesh, skinned (SkelBindingAPI): points in armature space, joint indices/weights
        Audio                    SpatialAudio: the speech, non-spatial, from the audio start frame to the end

Only long-stable API is used (present from USD 23.x, which Blender 4.x bundles, to 26.x). Matrices are transposed
from Blender's column-vector convention to USD's row vectors; time codes are frame numbers.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from .. import __version__
from ..errors import SdtError
from ..formats.atomic import _umask
from .scene import SkelScene, unique_name, usd_identifier

SUFFIXES = (".usd", ".usda", ".usdc")
SKELETON = "Skeleton"
AUDIO = "Audio"
DEFAULT_ANIMATION = "Anim"


def import_pxr() -> SimpleNamespace:
    """The pxr modules the writer and readback use, or an :class:`SdtError` saying how to get them.

    New .usdc files are written as crate 0.9 from the start (``USD_WRITE_NEW_USDC_FILES_AS_VERSION``, read when
    USD starts): SpatialAudio's ``timecode`` attributes need it, and USD would otherwise print a warning while it
    upgrades each file from 0.8. A value the user set is kept.
    """
    os.environ.setdefault("USD_WRITE_NEW_USDC_FILES_AS_VERSION", "0.9.0")
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, UsdUtils, Vt
    except ImportError as exc:
        raise SdtError("writing USD needs the pxr module (usd-core): run this in the project's core Python "
                       f"(.venv), or `pip install usd-core` into this one ({exc})") from exc
    return SimpleNamespace(Gf=Gf, Sdf=Sdf, Usd=Usd, UsdGeom=UsdGeom, UsdMedia=UsdMedia, UsdSkel=UsdSkel,
                           UsdUtils=UsdUtils, Vt=Vt)


def to_usd_matrices(matrices: np.ndarray) -> np.ndarray:
    """Blender (column vectors) -> USD (row vectors): the transpose of each 4x4 matrix."""
    return np.ascontiguousarray(np.swapaxes(np.asarray(matrices, np.float64), -1, -2))


def _vt(pxr: SimpleNamespace, kind: str, values: np.ndarray, dtype: type) -> Any:
    """A Vt array of ``kind`` (e.g. ``"Vec3fArray"``) from numpy, through FromNumpy where this pxr has it."""
    cls = getattr(pxr.Vt, kind)
    values = np.ascontiguousarray(values, dtype=dtype)
    if hasattr(cls, "FromNumpy"):
        return cls.FromNumpy(values)
    if kind == "QuatfArray":  # numpy rows are x, y, z, w; Gf.Quatf takes the real part first
        return cls([pxr.Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2])) for q in values])
    element = {"Vec3fArray": pxr.Gf.Vec3f, "Vec3hArray": pxr.Gf.Vec3h, "Matrix4dArray": pxr.Gf.Matrix4d}.get(kind)
    return cls(values.tolist() if element is None else [element(row.tolist()) for row in values])


def _temp_path(path: Path) -> Path:
    """An empty file beside ``path`` with the same suffix (USD picks the file format from the suffix)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    return Path(tmp)


def write_usd(scene: SkelScene, path: str | Path) -> Path:
    """Validate ``scene`` and write it to ``path`` atomically; returns the path.

    The stage is built in memory, exported to a temp file beside ``path`` and renamed over it, so a failure leaves
    an existing file untouched and never leaves half a file.
    """
    pxr = import_pxr()
    path = Path(path).absolute()
    if path.suffix.lower() not in SUFFIXES:
        raise SdtError(f"USD file {path} must end in one of {', '.join(SUFFIXES)}")
    scene.validate()
    stage = pxr.Usd.Stage.CreateInMemory()
    author_stage(pxr, stage, scene, path.parent)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_path(path)
    try:
        if not stage.GetRootLayer().Export(str(tmp), comment=f"sdt-gestures {__version__}"):
            raise SdtError(f"USD could not write {tmp}")
        tmp.chmod(0o666 & ~_umask())
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    layer = pxr.Sdf.Layer.Find(str(path))
    if layer is not None:  # a stage opened on the old file in this process would otherwise keep its old content
        layer.Reload(force=True)
    return path


def author_stage(pxr: SimpleNamespace, stage: Any, scene: SkelScene, folder: Path) -> None:
    """Author ``scene`` on ``stage``; ``folder`` is where the file will live (the audio path is relative to it)."""
    usd_geom = pxr.UsdGeom
    usd_geom.SetStageUpAxis(stage, usd_geom.Tokens.z)
    usd_geom.SetStageMetersPerUnit(stage, scene.meters_per_unit)
    stage.SetTimeCodesPerSecond(scene.fps)
    stage.SetFramesPerSecond(scene.fps)
    stage.SetStartTimeCode(scene.start_frame)
    stage.SetEndTimeCode(scene.end_frame)

    root = pxr.UsdSkel.Root.Define(stage, "/" + usd_identifier(scene.name))
    root.AddTransformOp().Set(pxr.Gf.Matrix4d(to_usd_matrices(scene.root_transform).tolist()))
    stage.SetDefaultPrim(root.GetPrim())
    taken = {SKELETON, AUDIO}
    skeleton = _write_skeleton(pxr, root.GetPath().AppendChild(SKELETON), stage, scene)
    for mesh in scene.meshes:
        name = unique_name(usd_identifier(mesh.name), taken)
        _write_mesh(pxr, stage, root.GetPath().AppendChild(name), mesh, skeleton)
    if scene.audio_path is not None:
        _write_audio(pxr, stage, root.GetPath().AppendChild(AUDIO), scene, folder)


def _write_skeleton(pxr: SimpleNamespace, where: Any, stage: Any, scene: SkelScene) -> Any:
    skel = pxr.UsdSkel.Skeleton.Define(stage, where)
    joints = scene.joint_paths()
    skel.CreateJointsAttr(joints)
    skel.CreateJointNamesAttr(scene.joint_names)
    skel.CreateBindTransformsAttr(_vt(pxr, "Matrix4dArray", to_usd_matrices(scene.bind_transforms), np.float64))
    skel.CreateRestTransformsAttr(_vt(pxr, "Matrix4dArray", to_usd_matrices(scene.rest_transforms), np.float64))

    anim = pxr.UsdSkel.Animation.Define(stage, where.AppendChild(usd_identifier(scene.animation_name or
                                                                                  DEFAULT_ANIMATION)))
    anim.CreateJointsAttr(joints)
    translations, rotations, scales = (anim.CreateTranslationsAttr(), anim.CreateRotationsAttr(),
                                       anim.CreateScalesAttr())
    quats_xyzw = scene.rotations[..., [1, 2, 3, 0]]  # w, x, y, z -> the x, y, z, w memory order of Gf.Quatf
    for i, frame in enumerate(scene.frames.tolist()):
        time = pxr.Usd.TimeCode(frame)
        translations.Set(_vt(pxr, "Vec3fArray", scene.translations[i], np.float32), time)
        rotations.Set(_vt(pxr, "QuatfArray", quats_xyzw[i], np.float32), time)
        scales.Set(_vt(pxr, "Vec3hArray", scene.scales[i], np.float16), time)
    pxr.UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    return skel


def _write_mesh(pxr: SimpleNamespace, stage: Any, where: Any, mesh: Any, skeleton: Any) -> None:
    usd_geom = pxr.UsdGeom
    geom = usd_geom.Mesh.Define(stage, where)
    points = _vt(pxr, "Vec3fArray", mesh.points, np.float32)
    geom.CreatePointsAttr(points)
    geom.CreateFaceVertexCountsAttr(_vt(pxr, "IntArray", mesh.face_vertex_counts, np.int32))
    geom.CreateFaceVertexIndicesAttr(_vt(pxr, "IntArray", mesh.face_vertex_indices, np.int32))
    geom.CreateSubdivisionSchemeAttr(usd_geom.Tokens.none)
    geom.CreateExtentAttr(usd_geom.PointBased.ComputeExtent(points))
    if mesh.normals is not None:
        geom.CreateNormalsAttr(_vt(pxr, "Vec3fArray", mesh.normals, np.float32))
        geom.SetNormalsInterpolation(usd_geom.Tokens.faceVarying)
    if mesh.display_color is not None:
        color = geom.CreateDisplayColorPrimvar(usd_geom.Tokens.constant)
        color.Set(_vt(pxr, "Vec3fArray", mesh.display_color[None], np.float32))
    binding = pxr.UsdSkel.BindingAPI.Apply(geom.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    size = mesh.joint_indices.shape[1]
    binding.CreateJointIndicesPrimvar(False, size).Set(_vt(pxr, "IntArray", mesh.joint_indices.reshape(-1),
                                                           np.int32))
    binding.CreateJointWeightsPrimvar(False, size).Set(_vt(pxr, "FloatArray", mesh.joint_weights.reshape(-1),
                                                           np.float32))
    binding.CreateGeomBindTransformAttr(pxr.Gf.Matrix4d(1.0))


def audio_asset_path(audio: str, folder: Path) -> str:
    """``audio`` relative to ``folder`` (``./x.wav``, ``../a/x.wav``) so the two can move together; absolute when
    there is no relative path (another drive on Windows). Forward slashes either way."""
    try:
        rel = os.path.relpath(audio, folder)
    except ValueError:
        return Path(audio).as_posix()
    rel = Path(rel).as_posix()
    return rel if rel.startswith("../") else "./" + rel


def _write_audio(pxr: SimpleNamespace, stage: Any, where: Any, scene: SkelScene, folder: Path) -> None:
    tokens = pxr.UsdMedia.Tokens
    audio = pxr.UsdMedia.SpatialAudio.Define(stage, where)
    audio.CreateFilePathAttr(pxr.Sdf.AssetPath(audio_asset_path(scene.audio_path or "", folder)))
    audio.CreateAuralModeAttr(tokens.nonSpatial)
    audio.CreatePlaybackModeAttr(tokens.onceFromStartToEnd)
    audio.CreateStartTimeAttr(pxr.Sdf.TimeCode(scene.audio_start_frame))
    audio.CreateEndTimeAttr(pxr.Sdf.TimeCode(scene.end_frame))
