"""Read a written UsdSkel file back through UsdSkel's own evaluation (``UsdSkel.Cache`` / ``SkeletonQuery``).

This is what the tests compare with Blender's evaluated pose and what ``sdt usd-inspect`` prints. Matrices come
back in **Blender's convention** (column vectors), keyed by Blender bone name (the Skeleton's ``jointNames``).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SdtError
from .writer import import_pxr


def _blender(matrices: Any) -> np.ndarray:
    """USD row-vector matrices (a Gf.Matrix4d or a Vt array of them) -> Blender's column-vector convention."""
    return np.swapaxes(np.array(matrices, dtype=np.float64), -1, -2)


def _first_of(stage: Any, type_name: str, under: Any) -> Any:
    for prim in stage.Traverse():
        if prim.GetTypeName() == type_name and prim.GetPath().HasPrefix(under.GetPath()):
            return prim
    return None


def read_joint_transforms(path: str | Path, frames: Iterable[float] = ()) -> dict[str, Any]:
    """What a UsdSkel file evaluates to at ``frames`` (time codes), as plain Python and numpy.

    Keys: ``skel_root``, ``skeleton``, ``animation`` (prim paths; ``animation`` None without one), ``up_axis``,
    ``meters_per_unit``, ``fps`` (time codes per second), ``frames_per_second``, ``start``, ``end`` (time codes),
    ``joint_order`` (Blender names), ``joint_paths``, ``root_world`` (4x4, the SkelRoot's world matrix),
    ``bind_transforms`` / ``rest_transforms`` ((J, 4, 4), armature space / parent-relative), ``skel_transforms``
    and ``local_transforms`` (``{frame: {bone: 4x4}}``: armature space and parent-relative), ``meshes`` and
    ``audio`` (the SpatialAudio prim's attributes, the file path resolved; None without one).
    """
    pxr = import_pxr()
    usd, usd_skel = pxr.Usd, pxr.UsdSkel
    frames = list(frames)
    stage = usd.Stage.Open(str(path))
    if stage is None:
        raise SdtError(f"cannot open USD file {path}")
    root_prim = stage.GetDefaultPrim()
    if not root_prim or not root_prim.IsA(usd_skel.Root):
        root_prim = _first_of(stage, "SkelRoot", stage.GetPseudoRoot())
    if root_prim is None:
        raise SdtError(f"{path} has no SkelRoot prim")
    skel_prim = _first_of(stage, "Skeleton", root_prim)
    if skel_prim is None:
        raise SdtError(f"{path}: SkelRoot {root_prim.GetPath()} holds no Skeleton")
    skel = usd_skel.Skeleton(skel_prim)
    cache = usd_skel.Cache()
    try:
        cache.Populate(usd_skel.Root(root_prim), usd.PrimDefaultPredicate)
    except TypeError:  # USD before 21.11 takes no predicate
        cache.Populate(usd_skel.Root(root_prim))
    query = cache.GetSkelQuery(skel)
    joint_paths = [str(t) for t in query.GetJointOrder()]
    names = skel.GetJointNamesAttr().Get()
    joint_order = [str(n) for n in names] if names else [p.rsplit("/", 1)[-1] for p in joint_paths]
    anim_query = query.GetAnimQuery()

    skel_transforms: dict[float, dict[str, np.ndarray]] = {}
    local_transforms: dict[float, dict[str, np.ndarray]] = {}
    for frame in frames:
        time = usd.TimeCode(float(frame))
        skel_m = _blender(query.ComputeJointSkelTransforms(time))
        local_m = _blender(query.ComputeJointLocalTransforms(time))
        skel_transforms[frame] = dict(zip(joint_order, skel_m, strict=True))
        local_transforms[frame] = dict(zip(joint_order, local_m, strict=True))

    root_world = _blender(pxr.UsdGeom.Xformable(root_prim).ComputeLocalToWorldTransform(usd.TimeCode.Default()))
    return {
        "path": str(path),
        "skel_root": str(root_prim.GetPath()),
        "skeleton": str(skel_prim.GetPath()),
        "animation": str(anim_query.GetPrim().GetPath()) if anim_query else None,
        "up_axis": str(pxr.UsdGeom.GetStageUpAxis(stage)),
        "meters_per_unit": pxr.UsdGeom.GetStageMetersPerUnit(stage),
        "fps": stage.GetTimeCodesPerSecond(),
        "frames_per_second": stage.GetFramesPerSecond(),
        "start": stage.GetStartTimeCode(),
        "end": stage.GetEndTimeCode(),
        "joint_order": joint_order,
        "joint_paths": joint_paths,
        "root_world": root_world,
        "bind_transforms": _blender(skel.GetBindTransformsAttr().Get()),
        "rest_transforms": _blender(skel.GetRestTransformsAttr().Get()),
        "skel_transforms": skel_transforms,
        "local_transforms": local_transforms,
        "meshes": [_mesh_summary(pxr, cache, query, prim, frames) for prim in stage.Traverse()
                   if prim.GetTypeName() == "Mesh"],
        "audio": _audio(pxr, stage),
    }


def _mesh_summary(pxr: Any, cache: Any, query: Any, prim: Any, frames: Iterable[float]) -> dict[str, Any]:
    """A mesh's counts and binding, and its points skinned by UsdSkel at each frame (``{frame: (V, 3)}``, in the
    skeleton's space: the meshes' geomBindTransform is the identity)."""
    mesh = pxr.UsdGeom.Mesh(prim)
    binding = pxr.UsdSkel.BindingAPI(prim)
    skinning = cache.GetSkinningQuery(prim)
    targets = binding.GetSkeletonRel().GetTargets() if binding.GetSkeletonRel() else []
    rest = mesh.GetPointsAttr().Get()
    skinned: dict[float, np.ndarray] = {}
    if skinning and rest is not None:
        for frame in frames:
            time = pxr.Usd.TimeCode(float(frame))
            points = mesh.GetPointsAttr().Get()
            if not skinning.ComputeSkinnedPoints(query.ComputeSkinningTransforms(time), points, time):
                raise SdtError(f"UsdSkel could not skin {prim.GetPath()} at frame {frame}")
            skinned[frame] = np.array(points, dtype=np.float64)
    return {"path": str(prim.GetPath()), "name": prim.GetName(), "points": len(rest or []),
            "faces": len(mesh.GetFaceVertexCountsAttr().Get() or []),
            "skeleton": str(targets[0]) if targets else None,
            "influences_per_point": skinning.GetNumInfluencesPerComponent() if skinning else 0,
            "skinned_points": skinned}


def _audio(pxr: Any, stage: Any) -> dict[str, Any] | None:
    for prim in stage.Traverse():
        if prim.GetTypeName() != "SpatialAudio":
            continue
        audio = pxr.UsdMedia.SpatialAudio(prim)
        asset = audio.GetFilePathAttr().Get()
        return {"path": str(prim.GetPath()), "file_path": asset.path if asset else None,
                "resolved": asset.resolvedPath or None if asset else None,
                "aural_mode": str(audio.GetAuralModeAttr().Get()),
                "playback_mode": str(audio.GetPlaybackModeAttr().Get()),
                "start_time": float(audio.GetStartTimeAttr().Get().GetValue()),
                "end_time": float(audio.GetEndTimeAttr().Get().GetValue()),
                "media_offset": float(audio.GetMediaOffsetAttr().Get())}
    return None


def compliance(path: str | Path) -> dict[str, list[str]]:
    """``UsdUtils.ComplianceChecker`` (not ARKit) on ``path``: its failed checks, errors and warnings."""
    pxr = import_pxr()
    checker_cls = getattr(pxr.UsdUtils, "ComplianceChecker", None)
    if checker_cls is None:
        raise SdtError("this usd-core has no UsdUtils.ComplianceChecker (removed in 26.8); use usd-core < 26.8")
    with warnings.catch_warnings():  # 24.11+ warns that it is deprecated (for the Usd Validation Framework)
        warnings.simplefilter("ignore", DeprecationWarning)
        checker = checker_cls(arkit=False, skipARKitRootLayerCheck=False, rootPackageOnly=False,
                              skipVariants=False, verbose=False)
    checker.CheckCompliance(str(path))
    return {"failed_checks": list(checker.GetFailedChecks()), "errors": list(checker.GetErrors()),
            "warnings": list(checker.GetWarnings())}


def to_json(readback: dict[str, Any]) -> dict[str, Any]:
    """:func:`read_joint_transforms`' result with numpy arrays as nested lists and frames as string keys."""
    def plain(value: Any) -> Any:
        if isinstance(value, np.ndarray):
            return value.tolist()
        if isinstance(value, dict):
            return {(f"{k:g}" if isinstance(k, float) else str(k)): plain(v) for k, v in value.items()}
        if isinstance(value, list):
            return [plain(v) for v in value]
        return value

    return plain(readback)
