"""The 121-point upper-body keypoint layout of Speech Drives Templates, and the transforms around it.

Source layout: OpenPose 137 points = BODY_25 (0-24) + face 70 (25-94) + left hand 21 (95-115) + right hand 21
(116-136). SDT keeps the upper body, makes every point relative to the neck and drops the neck, giving 121 points
(ShenhanQian/SpeechDrivesTemplates @ 7d2232a, ``pose_definition.md``).

Array conventions used throughout the project:

* ``(..., 121, 2)`` "point-major" arrays hold (x, y) per point: this is our public layout (take files, lifting).
* ``(..., 2, 121)`` "coordinate-major" arrays are the reference model's layout: row 0 all x, row 1 all y.
* Coordinates are image pixels, x right and y down, relative to the neck.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from .errors import KeypointError

LAYOUT_NAME: Final = "sdt-121"
NUM_POINTS: Final = 121
NUM_OPENPOSE_POINTS: Final = 137

# Body points of the 121 layout.
NOSE: Final = 0
R_SHOULDER: Final = 1
R_ELBOW: Final = 2
R_WRIST: Final = 3
L_SHOULDER: Final = 4
L_ELBOW: Final = 5
L_WRIST: Final = 6
R_EYE: Final = 7
L_EYE: Final = 8

BODY: Final = tuple(range(0, 9))
FACE: Final = tuple(range(9, 79))  # face-70 point f is 121-index 9 + f
LEFT_HAND: Final = tuple(range(79, 100))  # hand-21 point h is 79 + h
RIGHT_HAND: Final = tuple(range(100, 121))  # hand-21 point h is 100 + h

FACE_OFFSET: Final = 9
LEFT_HAND_OFFSET: Final = 79
RIGHT_HAND_OFFSET: Final = 100

HEAD_ROOT: Final = FACE_OFFSET + 30  # 39: face-70 #30, the nose tip; the face hangs from it
UPPER_LIP_INNER: Final = FACE_OFFSET + 62  # 71: inner upper-lip centre (lip-sync metric)
LOWER_LIP_INNER: Final = FACE_OFFSET + 66  # 75: inner lower-lip centre (lip-sync metric)

# OpenPose-137 indices kept, in 121 order: nose, shoulders/elbows/wrists, eyes, face, hands.
# The neck (137 #1) is the root: subtracted from every point, then dropped.
OPENPOSE_NECK: Final = 1
FROM_137: Final = (0, 2, 3, 4, 5, 6, 7, 15, 16, *range(25, 137))

# Face-70 groups (dlib / OpenPose face convention).
FACE_JAW: Final = tuple(range(0, 17))
FACE_R_BROW: Final = tuple(range(17, 22))
FACE_L_BROW: Final = tuple(range(22, 27))
FACE_NOSE_BRIDGE: Final = tuple(range(27, 31))
FACE_NOSE_BASE: Final = tuple(range(31, 36))
FACE_R_EYE: Final = tuple(range(36, 42))
FACE_L_EYE: Final = tuple(range(42, 48))
FACE_OUTER_LIPS: Final = tuple(range(48, 60))
FACE_INNER_LIPS: Final = tuple(range(60, 68))
FACE_PUPILS: Final = (68, 69)

# Hand-21: 0 wrist, then four joints per finger from the palm outwards.
HAND_FINGERS: Final = {
    "thumb": (1, 2, 3, 4),
    "index": (5, 6, 7, 8),
    "middle": (9, 10, 11, 12),
    "ring": (13, 14, 15, 16),
    "pinky": (17, 18, 19, 20),
}


def _chain(points: tuple[int, ...], *, closed: bool = False) -> list[tuple[int, int]]:
    pairs = list(itertools.pairwise(points))
    if closed:
        pairs.append((points[-1], points[0]))
    return pairs


def _offset(pairs: list[tuple[int, int]], offset: int) -> tuple[tuple[int, int], ...]:
    return tuple((a + offset, b + offset) for a, b in pairs)


# Limb pairs for drawing, in 121 indices: body lines (shoulder line and both arms), face contours, finger chains.
BODY_LIMBS: Final = ((R_SHOULDER, L_SHOULDER), (R_SHOULDER, R_ELBOW), (R_ELBOW, R_WRIST),
                     (L_SHOULDER, L_ELBOW), (L_ELBOW, L_WRIST))
_FACE_PAIRS = (
    _chain(FACE_JAW) + _chain(FACE_R_BROW) + _chain(FACE_L_BROW) + _chain(FACE_NOSE_BRIDGE)
    + _chain(FACE_NOSE_BASE) + _chain(FACE_R_EYE, closed=True) + _chain(FACE_L_EYE, closed=True)
    + _chain(FACE_OUTER_LIPS, closed=True) + _chain(FACE_INNER_LIPS, closed=True)
)
FACE_LIMBS: Final = _offset(_FACE_PAIRS, FACE_OFFSET)
_HAND_PAIRS = [pair for finger in HAND_FINGERS.values() for pair in _chain((0, *finger))]
LEFT_HAND_LIMBS: Final = _offset(_HAND_PAIRS, LEFT_HAND_OFFSET)
RIGHT_HAND_LIMBS: Final = _offset(_HAND_PAIRS, RIGHT_HAND_OFFSET)
LIMBS: Final = BODY_LIMBS + FACE_LIMBS + LEFT_HAND_LIMBS + RIGHT_HAND_LIMBS

# Hierarchical ("parted") representation: (root, children). Roots themselves stay neck-relative.
HIERARCHY: Final = (
    (HEAD_ROOT, tuple(i for i in FACE if i != HEAD_ROOT)),
    (L_WRIST, LEFT_HAND),
    (R_WRIST, RIGHT_HAND),
)


def _check_points(poses: np.ndarray, axis_len: int, what: str) -> None:
    if poses.ndim < 2 or poses.shape[-1] != 2 or poses.shape[-2] != axis_len:
        raise KeypointError(f"{what}: expected an array of shape (..., {axis_len}, 2), got {poses.shape}")


def from_openpose137(poses: np.ndarray) -> np.ndarray:
    """Convert OpenPose-137 points to the neck-relative 121 layout.

    Args:
        poses: ``(..., 137, 2)`` or ``(..., 137, 3)`` pixels (a third column, the confidence, is dropped).

    Returns:
        ``(..., 121, 2)`` neck-relative pixels.
    """
    poses = np.asarray(poses)
    if poses.ndim < 2 or poses.shape[-2] != NUM_OPENPOSE_POINTS or poses.shape[-1] not in (2, 3):
        raise KeypointError(f"OpenPose keypoints: expected shape (..., 137, 2|3), got {poses.shape}")
    xy = poses[..., :2]
    return xy[..., FROM_137, :] - xy[..., OPENPOSE_NECK : OPENPOSE_NECK + 1, :]


def to_hierarchical(poses: np.ndarray) -> np.ndarray:
    """Neck-relative global 121 points ``(..., 121, 2)`` -> face relative to the nose tip, hands to the wrists."""
    poses = np.asarray(poses)
    _check_points(poses, NUM_POINTS, "to_hierarchical")
    out = poses.copy()
    for root, children in HIERARCHY:
        out[..., children, :] -= poses[..., root : root + 1, :]
    return out


def to_global(poses: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_hierarchical`: add the roots back, ``(..., 121, 2)``."""
    poses = np.asarray(poses)
    _check_points(poses, NUM_POINTS, "to_global")
    out = poses.copy()
    for root, children in HIERARCHY:  # roots are never children of one another, so the order is free
        out[..., children, :] += poses[..., root : root + 1, :]
    return out


def shoulder_width(poses: np.ndarray) -> np.ndarray:
    """Distance between the shoulders, ``(..., 121, 2)`` -> ``(...)``."""
    poses = np.asarray(poses)
    _check_points(poses, NUM_POINTS, "shoulder_width")
    return np.linalg.norm(poses[..., R_SHOULDER, :] - poses[..., L_SHOULDER, :], axis=-1)


def lip_opening(poses: np.ndarray) -> np.ndarray:
    """Inner-lip opening in the poses' units, ``(..., 121, 2)`` -> ``(...)`` (global or hierarchical alike)."""
    poses = np.asarray(poses)
    _check_points(poses, NUM_POINTS, "lip_opening")
    return np.linalg.norm(poses[..., LOWER_LIP_INNER, :] - poses[..., UPPER_LIP_INNER, :], axis=-1)


# The reference's common shoulder width: Oliver's raw 331.085 px times his scale factor 0.95492.
REFERENCE_SHOULDER_WIDTH_PX: Final = 331.085 * 0.9549234615419752


@dataclass(frozen=True)
class SpeakerStats:
    """Per-speaker normalisation: ``normalised = (pose - mean) / std``; output pixels = global pose × scale.

    ``mean`` and ``std`` are ``(121, 2)`` in the space the model works in (``hierarchical`` or global),
    ``scale_factor`` brings the speaker to the common ~316 px shoulder width of the reference.
    """

    mean: np.ndarray
    std: np.ndarray
    scale_factor: float
    hierarchical: bool = True
    name: str = ""

    def __post_init__(self) -> None:
        for label, arr in (("mean", self.mean), ("std", self.std)):
            if np.shape(arr) != (NUM_POINTS, 2):
                raise KeypointError(f"speaker stats {label}: expected shape (121, 2), got {np.shape(arr)}")
            if not np.all(np.isfinite(arr)):
                raise KeypointError(f"speaker stats {label} contains non-finite values")
        if np.any(np.asarray(self.std) <= 0):
            raise KeypointError("speaker stats std must be positive everywhere")
        if not (np.isfinite(self.scale_factor) and self.scale_factor > 0):
            raise KeypointError(f"speaker scale_factor must be positive, got {self.scale_factor}")

    @classmethod
    def from_flat(cls, mean: np.ndarray, std: np.ndarray, scale_factor: float, *, hierarchical: bool = True,
                  name: str = "") -> SpeakerStats:
        """From the reference's flat 242-vectors (all 121 x, then all 121 y)."""
        mean, std = np.asarray(mean, np.float64), np.asarray(std, np.float64)
        for label, arr in (("mean", mean), ("std", std)):
            if arr.shape != (2 * NUM_POINTS,):
                raise KeypointError(f"speaker stats {label}: expected 242 values, got shape {arr.shape}")
        return cls(mean.reshape(2, NUM_POINTS).T.copy(), std.reshape(2, NUM_POINTS).T.copy(),
                   float(scale_factor), hierarchical, name)

    def to_flat(self) -> dict[str, object]:
        """The reference's flat layout, JSON-ready (stored in a model's config)."""
        return {"name": self.name, "hierarchical": self.hierarchical, "scale_factor": self.scale_factor,
                "mean": np.asarray(self.mean).T.reshape(-1).tolist(),
                "std": np.asarray(self.std).T.reshape(-1).tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> SpeakerStats:
        return cls.from_flat(d["mean"], d["std"], d["scale_factor"], hierarchical=bool(d.get("hierarchical", True)),
                             name=str(d.get("name", "")))

    def normalise(self, poses: np.ndarray) -> np.ndarray:
        """Neck-relative global pixels ``(..., 121, 2)`` -> the model's normalised space."""
        poses = np.asarray(poses, np.float64)
        if self.hierarchical:
            poses = to_hierarchical(poses)
        return (poses - self.mean) / self.std

    def denormalise(self, normalised: np.ndarray) -> np.ndarray:
        """The model's normalised space ``(..., 121, 2)`` -> global neck-relative pixels, scale factor applied.

        This is the reference's ``get_final_results``; its metrics are measured in this space.
        """
        poses = np.asarray(normalised, np.float64) * self.std + self.mean
        if self.hierarchical:
            poses = to_global(poses)
        return poses * self.scale_factor


def load_reference_speaker_stats(path: str | Path, speaker: str, *, hierarchical: bool = True) -> SpeakerStats:
    """Read one speaker from the reference's statistics tables (``sdt_speakers_stat.json``)."""
    path = Path(path)
    try:
        tables = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise KeypointError(f"cannot read speaker statistics {path}: {exc}") from exc
    table_name = "SPEAKERS_STAT_121_parted" if hierarchical else "SPEAKERS_STAT_121"
    table = tables.get(table_name, {})
    if speaker not in table:
        raise KeypointError(f"speaker {speaker!r} is not in {table_name} of {path}; known: {sorted(table)}")
    entry = table[speaker]
    return SpeakerStats.from_flat(entry["mean"], entry["std"], entry["scale_factor"], hierarchical=hierarchical,
                                  name=speaker)


def points_to_coords(poses: np.ndarray) -> np.ndarray:
    """Point-major ``(..., 121, 2)`` -> the reference's coordinate-major ``(..., 2, 121)``."""
    return np.swapaxes(np.asarray(poses), -1, -2)


def coords_to_points(poses: np.ndarray) -> np.ndarray:
    """The reference's coordinate-major ``(..., 2, 121)`` -> point-major ``(..., 121, 2)``."""
    return np.swapaxes(np.asarray(poses), -1, -2)
