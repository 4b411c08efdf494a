"""The skeleton scene: what the add-on takes from an armature, its skinned meshes and its baked action (numpy only).

Blender fills a :class:`SkelScene` and saves it (``.npz``); the core's Python, which has ``pxr``, loads it and writes
the USD file (:func:`sdt_core.usdskel.writer.write_usd`). Every matrix is in **Blender's convention**: column
vectors, translation in the last column, shape ``(..., 4, 4)``, float64. Up is +Z.

The file is one ``.npz``: the arrays under the names below, plus ``header``, a JSON string holding the scalars,
strings and the mesh list (``{"format": "sdt-skel-scene", "version": 1, ...}``); see docs/usd_export.md.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SdtError
from ..formats.atomic import atomic_write

SCENE_FORMAT = "sdt-skel-scene"
SCENE_VERSION = 1
UNIT_TOLERANCE = 1e-4  # how far a quaternion's norm or a vertex's weight sum may be from 1
_SCENE_ARRAYS = ("root_transform", "joint_parents", "bind_transforms", "rest_transforms", "frames", "translations",
                 "rotations", "scales")
_MESH_ARRAYS = ("points", "face_vertex_counts", "face_vertex_indices", "joint_indices", "joint_weights")
_MESH_OPTIONAL = ("normals", "display_color")


def usd_identifier(name: str) -> str:
    """``name`` as a USD prim name / joint token: ASCII letters, digits and ``_``, not starting with a digit.

    Every other character becomes ``_`` (``upper_arm.L`` -> ``upper_arm_L``), so the result is the same whichever
    USD version reads it.
    """
    ident = "".join(c if (c.isascii() and c.isalnum()) or c == "_" else "_" for c in name)
    return "_" + ident if not ident or ident[0].isdigit() else ident


def unique_name(name: str, taken: set[str]) -> str:
    """``name``, or ``name_1``, ``name_2``, ... : the first one not in ``taken`` (which it is then added to)."""
    candidate, number = name, 0
    while candidate in taken:
        number += 1
        candidate = f"{name}_{number}"
    taken.add(candidate)
    return candidate


def joint_paths(names: list[str], parents: np.ndarray) -> list[str]:
    """UsdSkel joint tokens from the hierarchy: ``hips``, ``hips/spine``, ... ; names made identifiers, unique among
    siblings (``a.L`` and ``a_L`` under one parent become ``a_L`` and ``a_L_1``). Parents must come first."""
    taken: dict[int, set[str]] = {}
    paths: list[str] = []
    for name, parent in zip(names, (int(p) for p in parents), strict=True):
        leaf = unique_name(usd_identifier(name), taken.setdefault(parent, set()))
        paths.append(leaf if parent < 0 else f"{paths[parent]}/{leaf}")
    return paths


def _array(value: Any, dtype: type) -> np.ndarray:
    return np.asarray(value, dtype=dtype)


@dataclass
class SkelMesh:
    """One skinned mesh, in its rest shape, in armature space."""

    name: str
    points: np.ndarray  # (V, 3) rest positions, armature space
    face_vertex_counts: np.ndarray  # (P,) vertices per face
    face_vertex_indices: np.ndarray  # (N,) N = face_vertex_counts.sum()
    joint_indices: np.ndarray  # (V, K) int, into SkelScene.joint_names
    joint_weights: np.ndarray  # (V, K) float, each row sums to 1, padded with weight 0
    normals: np.ndarray | None = None  # (N, 3) face-varying, or None
    display_color: np.ndarray | None = None  # (3,) linear RGB, or None

    def __post_init__(self) -> None:
        self.points = _array(self.points, np.float64)
        self.face_vertex_counts = _array(self.face_vertex_counts, np.int64)
        self.face_vertex_indices = _array(self.face_vertex_indices, np.int64)
        self.joint_indices = _array(self.joint_indices, np.int64)
        self.joint_weights = _array(self.joint_weights, np.float64)
        if self.normals is not None:
            self.normals = _array(self.normals, np.float64)
        if self.display_color is not None:
            self.display_color = _array(self.display_color, np.float64)

    def validate(self, num_joints: int) -> None:
        where = f"mesh {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise SdtError(f"a mesh needs a non-empty name, got {self.name!r}")
        _check_shape(self.points, (None, 3), f"{where} points")
        _check_finite(self.points, f"{where} points")
        num_points = self.points.shape[0]
        _check_shape(self.face_vertex_counts, (None,), f"{where} face_vertex_counts")
        _check_shape(self.face_vertex_indices, (None,), f"{where} face_vertex_indices")
        if self.face_vertex_counts.size and self.face_vertex_counts.min() < 3:
            raise SdtError(f"{where}: every face needs at least 3 vertices, face "
                           f"{int(np.argmin(self.face_vertex_counts))} has {int(self.face_vertex_counts.min())}")
        total = int(self.face_vertex_counts.sum())
        if total != self.face_vertex_indices.size:
            raise SdtError(f"{where}: face_vertex_counts add up to {total} but there are "
                           f"{self.face_vertex_indices.size} face_vertex_indices")
        _check_indices(self.face_vertex_indices, num_points, f"{where} face_vertex_indices", "points")
        _check_shape(self.joint_indices, (num_points, None), f"{where} joint_indices")
        _check_shape(self.joint_weights, self.joint_indices.shape, f"{where} joint_weights")
        if self.joint_indices.shape[1] < 1:
            raise SdtError(f"{where}: joint_indices need at least one influence per point (K >= 1)")
        _check_indices(self.joint_indices, num_joints, f"{where} joint_indices", "joints")
        _check_finite(self.joint_weights, f"{where} joint_weights")
        if self.joint_weights.size and self.joint_weights.min() < 0:
            raise SdtError(f"{where}: joint_weights must not be negative, found {self.joint_weights.min():g}")
        sums = self.joint_weights.sum(axis=1)
        bad = np.flatnonzero(np.abs(sums - 1.0) > UNIT_TOLERANCE)
        if bad.size:
            raise SdtError(f"{where}: joint_weights of point {int(bad[0])} sum to {sums[bad[0]]:.6g}, not 1 "
                           f"({bad.size} points like it); normalise them, and give unweighted points to a joint")
        if self.normals is not None:
            _check_shape(self.normals, (self.face_vertex_indices.size, 3), f"{where} normals (face-varying)")
            _check_finite(self.normals, f"{where} normals")
        if self.display_color is not None:
            _check_shape(self.display_color, (3,), f"{where} display_color")
            _check_finite(self.display_color, f"{where} display_color")


@dataclass
class SkelScene:
    """An armature with its skinned meshes and one baked action, ready to be written as UsdSkel."""

    name: str  # the armature object's name (the SkelRoot's, made an identifier)
    fps: float
    start_frame: int
    end_frame: int
    meters_per_unit: float
    root_transform: np.ndarray  # (4, 4) the armature object's world matrix
    joint_names: list[str]  # Blender bone names, parents before children
    joint_parents: np.ndarray  # (J,) int, -1 for a root
    bind_transforms: np.ndarray  # (J, 4, 4) armature-space rest matrices (bone.matrix_local)
    rest_transforms: np.ndarray  # (J, 4, 4) parent-relative rest matrices
    frames: np.ndarray  # (F,) int, the frame numbers sampled, increasing
    translations: np.ndarray  # (F, J, 3) parent-relative pose per frame
    rotations: np.ndarray  # (F, J, 4) unit quaternions w, x, y, z
    scales: np.ndarray  # (F, J, 3)
    animation_name: str = ""  # the action's name ("" -> "Anim")
    meshes: list[SkelMesh] = field(default_factory=list)
    audio_path: str | None = None  # absolute
    audio_start_frame: int = 1

    def __post_init__(self) -> None:
        self.fps, self.meters_per_unit = float(self.fps), float(self.meters_per_unit)
        self.start_frame, self.end_frame = int(self.start_frame), int(self.end_frame)
        self.audio_start_frame = int(self.audio_start_frame)
        self.joint_names = [str(n) for n in self.joint_names]
        self.root_transform = _array(self.root_transform, np.float64)
        self.joint_parents = _array(self.joint_parents, np.int64)
        self.bind_transforms = _array(self.bind_transforms, np.float64)
        self.rest_transforms = _array(self.rest_transforms, np.float64)
        self.frames = _array(self.frames, np.int64)
        self.translations = _array(self.translations, np.float64)
        self.rotations = _array(self.rotations, np.float64)
        self.scales = _array(self.scales, np.float64)

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def num_frames(self) -> int:
        return int(self.frames.shape[0])

    def joint_paths(self) -> list[str]:
        """The UsdSkel joint tokens the writer gives these bones (see :func:`joint_paths`)."""
        return joint_paths(self.joint_names, self.joint_parents)

    def validate(self) -> None:
        """Raise :class:`SdtError` naming the first problem: a wrong shape, an order, a value out of range."""
        if not isinstance(self.name, str) or not self.name:
            raise SdtError(f"the scene needs a non-empty name (the armature's), got {self.name!r}")
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise SdtError(f"fps must be a positive number, got {self.fps}")
        if not (math.isfinite(self.meters_per_unit) and self.meters_per_unit > 0):
            raise SdtError(f"meters_per_unit must be a positive number, got {self.meters_per_unit}")
        if self.start_frame > self.end_frame:
            raise SdtError(f"start_frame {self.start_frame} is after end_frame {self.end_frame}")
        _check_matrices(self.root_transform, (4, 4), "root_transform")
        count = self.num_joints
        if count == 0:
            raise SdtError("the scene has no joints; an armature needs at least one bone")
        if len(set(self.joint_names)) != count or not all(self.joint_names):
            raise SdtError(f"joint_names must be non-empty and unique, got {self.joint_names}")
        _check_shape(self.joint_parents, (count,), "joint_parents")
        for i, parent in enumerate(self.joint_parents.tolist()):
            if not -1 <= parent < i:
                raise SdtError(f"joint {i} ({self.joint_names[i]!r}) has parent {parent}: every parent must come "
                               f"before its child (-1 for a root)")
        _check_matrices(self.bind_transforms, (count, 4, 4), "bind_transforms")
        _check_matrices(self.rest_transforms, (count, 4, 4), "rest_transforms")
        _check_shape(self.frames, (None,), "frames")
        frames = self.num_frames
        if frames == 0:
            raise SdtError("the scene has no frames; sample the action at least once")
        if frames > 1 and np.any(np.diff(self.frames) <= 0):
            raise SdtError(f"frames must increase strictly, got {self.frames.tolist()[:10]}...")
        if self.frames[0] < self.start_frame or self.frames[-1] > self.end_frame:
            raise SdtError(f"frames {int(self.frames[0])}..{int(self.frames[-1])} lie outside the scene range "
                           f"{self.start_frame}..{self.end_frame}")
        for key, width in (("translations", 3), ("rotations", 4), ("scales", 3)):
            value = getattr(self, key)
            _check_shape(value, (frames, count, width), key)
            _check_finite(value, key)
        lengths = np.linalg.norm(self.rotations, axis=-1)
        bad = np.argwhere(np.abs(lengths - 1.0) > UNIT_TOLERANCE)
        if bad.size:
            f, j = (int(v) for v in bad[0])
            raise SdtError(f"rotation of joint {self.joint_names[j]!r} at frame {int(self.frames[f])} is not a unit "
                           f"quaternion (length {lengths[f, j]:.6g}); rotations are w, x, y, z and must be normalised")
        if not isinstance(self.animation_name, str):
            raise SdtError(f"animation_name must be a string, got {self.animation_name!r}")
        names = [mesh.name for mesh in self.meshes]
        if len(set(names)) != len(names):
            raise SdtError(f"mesh names must be unique, got {names}")
        for mesh in self.meshes:
            mesh.validate(count)
        if self.audio_path is not None:
            if not isinstance(self.audio_path, str) or not Path(self.audio_path).is_absolute():
                raise SdtError(f"audio_path must be an absolute path, got {self.audio_path!r}")
            if not Path(self.audio_path).is_file():
                raise SdtError(f"audio file {self.audio_path} does not exist")

    # ---- the scene file --------------------------------------------------------------------------------------
    def _header(self) -> dict[str, Any]:
        return {"format": SCENE_FORMAT, "version": SCENE_VERSION, "name": self.name, "fps": float(self.fps),
                "start_frame": int(self.start_frame), "end_frame": int(self.end_frame),
                "meters_per_unit": float(self.meters_per_unit), "joint_names": self.joint_names,
                "animation_name": self.animation_name, "audio_path": self.audio_path,
                "audio_start_frame": int(self.audio_start_frame),
                "meshes": [{"name": m.name, **{k: getattr(m, k) is not None for k in _MESH_OPTIONAL}}
                           for m in self.meshes]}

    def save(self, path: str | Path) -> Path:
        """Write the scene atomically as one ``.npz`` (uncompressed: it is a hand-over file, speed matters)."""
        arrays: dict[str, np.ndarray] = {key: getattr(self, key) for key in _SCENE_ARRAYS}
        for i, mesh in enumerate(self.meshes):
            for key in _MESH_ARRAYS + _MESH_OPTIONAL:
                if getattr(mesh, key) is not None:
                    arrays[f"mesh{i}_{key}"] = getattr(mesh, key)
        arrays["header"] = np.asarray(json.dumps(self._header()))
        return atomic_write(path, lambda f: np.savez(f, **arrays))

    @classmethod
    def load(cls, path: str | Path) -> SkelScene:
        """Read a scene written by :meth:`save`; a file of another format or version is refused by name."""
        try:
            with np.load(path, allow_pickle=False) as z:
                data: dict[str, Any] = {key: z[key] for key in z.files}
            header = json.loads(str(data.pop("header")))
        except (OSError, ValueError, KeyError, EOFError) as exc:
            raise SdtError(f"cannot read skeleton scene file {path}: {exc}") from exc
        if not isinstance(header, dict) or header.get("format") != SCENE_FORMAT:
            found = header.get("format") if isinstance(header, dict) else None
            raise SdtError(f"{path} is not a skeleton scene file (format {found!r}, expected {SCENE_FORMAT!r})")
        if header.get("version") != SCENE_VERSION:
            raise SdtError(f"{path}: skeleton scene version {header.get('version')!r} is not {SCENE_VERSION}")
        try:
            meshes = [SkelMesh(name=entry["name"], **_saved_mesh_arrays(data, i, entry))
                      for i, entry in enumerate(header["meshes"])]
            return cls(name=header["name"], fps=header["fps"], start_frame=header["start_frame"],
                       end_frame=header["end_frame"], meters_per_unit=header["meters_per_unit"],
                       joint_names=header["joint_names"], animation_name=header["animation_name"], meshes=meshes,
                       audio_path=header["audio_path"], audio_start_frame=header["audio_start_frame"],
                       **{key: data[key] for key in _SCENE_ARRAYS})
        except KeyError as exc:
            raise SdtError(f"skeleton scene file {path} lacks {exc}") from exc


def _saved_mesh_arrays(data: dict[str, Any], i: int, entry: dict[str, Any]) -> dict[str, Any]:
    """The arrays of mesh ``i`` in a saved scene, by field name; an optional one is None where the header says so."""
    arrays = {key: data[f"mesh{i}_{key}"] for key in _MESH_ARRAYS}
    return arrays | {key: data[f"mesh{i}_{key}"] if entry[key] else None for key in _MESH_OPTIONAL}


def _check_shape(value: np.ndarray, shape: tuple[int | None, ...], what: str) -> None:
    """``None`` in ``shape`` matches any length."""
    if value.ndim != len(shape) or any(
            want is not None and got != want for got, want in zip(value.shape, shape, strict=True)):
        wanted = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
        raise SdtError(f"{what} must have shape {wanted}, got {value.shape}")


def _check_finite(value: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(value)):
        raise SdtError(f"{what} hold NaN or infinite values (first at index "
                       f"{tuple(int(i) for i in np.argwhere(~np.isfinite(value))[0])})")


def _check_matrices(value: np.ndarray, shape: tuple[int, ...], what: str) -> None:
    """Affine 4x4 matrices in Blender's convention: finite, last row 0 0 0 1."""
    _check_shape(value, shape, what)
    _check_finite(value, what)
    if not np.allclose(value[..., 3, :], (0.0, 0.0, 0.0, 1.0), atol=1e-6):
        raise SdtError(f"{what} are not affine matrices in Blender's convention (the last row must be 0 0 0 1, "
                       "translation in the last column)")


def _check_indices(value: np.ndarray, size: int, what: str, of: str) -> None:
    if value.size and (value.min() < 0 or value.max() >= size):
        bad = value.min() if value.min() < 0 else value.max()
        raise SdtError(f"{what} hold index {int(bad)}, out of range for {size} {of}")
