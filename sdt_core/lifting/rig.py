"""The rig's own rest-pose facts that lifting needs: shoulder joints, arm segment lengths, neck and head.

Everything is in rig space and rig units (Blender armature space: Z up, the character faces −Y, its left side is
+X). A T-pose rig, an A-pose rig and a rig with short arms give different measurements; lifting reads every length
from here and assumes none. The Blender side measures the armature (bone heads of the upper arm, forearm, hand,
neck and head) and sends a :meth:`RigMeasurements.to_dict` across the process boundary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Final

import numpy as np

from ..errors import KeypointError

FORMAT: Final = "sdt-rig-measurements"
VERSION: Final = 1

Vec3 = tuple[float, float, float]


def _vec3(value: Any, label: str) -> Vec3:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,):
        raise KeypointError(f"rig {label}: expected 3 coordinates (x, y, z), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise KeypointError(f"rig {label} has non-finite coordinates {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _length(value: Any, label: str, *, optional: bool = False) -> float | None:
    if value is None and optional:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise KeypointError(f"rig {label} must be a number, got {value!r}") from exc
    if not (math.isfinite(v) and v > 0.0):
        raise KeypointError(f"rig {label} must be a positive length, got {v}")
    return v


@dataclass(frozen=True)
class RigMeasurements:
    """Rest-pose measurements of one armature, in its own units (metres, centimetres, ...).

    Attributes:
        shoulder_right, shoulder_left: ``(x, y, z)`` upper-arm joint (bone head) positions.
        upper_arm_right, upper_arm_left: shoulder-elbow lengths.
        forearm_right, forearm_left: elbow-wrist lengths.
        neck: ``(x, y, z)`` neck base (the 2-D keypoints' origin is placed here).
        head: ``(x, y, z)`` head joint (pivot of the head rotation; must be above the neck).
        hand_right, hand_left: wrist to middle-finger knuckle lengths, optional (not used by the lift itself).
        name: free label (the armature's name).
    """

    shoulder_right: Vec3
    shoulder_left: Vec3
    upper_arm_right: float
    upper_arm_left: float
    forearm_right: float
    forearm_left: float
    neck: Vec3
    head: Vec3
    hand_right: float | None = None
    hand_left: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        for label in ("shoulder_right", "shoulder_left", "neck", "head"):
            object.__setattr__(self, label, _vec3(getattr(self, label), label))
        for label in ("upper_arm_right", "upper_arm_left", "forearm_right", "forearm_left"):
            object.__setattr__(self, label, _length(getattr(self, label), label))
        for label in ("hand_right", "hand_left"):
            object.__setattr__(self, label, _length(getattr(self, label), label, optional=True))
        object.__setattr__(self, "name", str(self.name))
        if self.shoulder_left[0] <= self.shoulder_right[0]:
            raise KeypointError(
                f"rig shoulders: the left shoulder must have the larger X (rig space: the character faces −Y, its "
                f"left is +X); got left x={self.shoulder_left[0]}, right x={self.shoulder_right[0]}")
        if self.shoulder_width <= 0.0:
            raise KeypointError("rig shoulder width (in the X-Z plane) must be positive")
        if self.head[2] <= self.neck[2]:
            raise KeypointError(f"rig head must be above the neck (Z up): head z={self.head[2]}, "
                                f"neck z={self.neck[2]}")

    # ------------------------------------------------------------------------------------------------------
    # Array views, side index 0 = right, 1 = left

    @property
    def shoulders(self) -> np.ndarray:
        """``(2, 3)`` shoulder joints, row 0 right, row 1 left."""
        return np.array([self.shoulder_right, self.shoulder_left], dtype=np.float64)

    @property
    def upper_arms(self) -> np.ndarray:
        """``(2,)`` upper-arm lengths (right, left)."""
        return np.array([self.upper_arm_right, self.upper_arm_left], dtype=np.float64)

    @property
    def forearms(self) -> np.ndarray:
        """``(2,)`` forearm lengths (right, left)."""
        return np.array([self.forearm_right, self.forearm_left], dtype=np.float64)

    @property
    def shoulder_width(self) -> float:
        """Distance between the shoulder joints projected on the X-Z (image) plane."""
        d = np.subtract(self.shoulder_left, self.shoulder_right)
        return float(np.hypot(d[0], d[2]))

    # ------------------------------------------------------------------------------------------------------
    # Construction and exchange

    @classmethod
    def from_joints(cls, *, shoulder_right: Any, elbow_right: Any, wrist_right: Any, shoulder_left: Any,
                    elbow_left: Any, wrist_left: Any, neck: Any, head: Any, hand_tip_right: Any = None,
                    hand_tip_left: Any = None, name: str = "") -> RigMeasurements:
        """Measurements from rest-pose joint positions (each ``(3,)``, rig space), as the Blender side reads them."""
        pts = {k: _vec3(v, k) for k, v in (("shoulder_right", shoulder_right), ("elbow_right", elbow_right),
                                          ("wrist_right", wrist_right), ("shoulder_left", shoulder_left),
                                          ("elbow_left", elbow_left), ("wrist_left", wrist_left))}

        def dist(a: Any, b: Any) -> float:
            return float(np.linalg.norm(np.subtract(a, b)))

        hands = [None if tip is None else dist(_vec3(tip, f"hand_tip_{side}"), pts[f"wrist_{side}"])
                 for tip, side in ((hand_tip_right, "right"), (hand_tip_left, "left"))]
        return cls(shoulder_right=pts["shoulder_right"], shoulder_left=pts["shoulder_left"],
                   upper_arm_right=dist(pts["elbow_right"], pts["shoulder_right"]),
                   upper_arm_left=dist(pts["elbow_left"], pts["shoulder_left"]),
                   forearm_right=dist(pts["wrist_right"], pts["elbow_right"]),
                   forearm_left=dist(pts["wrist_left"], pts["elbow_left"]),
                   neck=neck, head=head, hand_right=hands[0], hand_left=hands[1], name=name)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (lists, floats, ``None``), with a format tag and version."""
        out: dict[str, Any] = {"format": FORMAT, "version": VERSION}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RigMeasurements:
        """Inverse of :meth:`to_dict`; rejects unknown keys, missing keys and other versions."""
        if not isinstance(d, dict):
            raise KeypointError(f"rig measurements must be a dict, got {type(d).__name__}")
        if d.get("format", FORMAT) != FORMAT:
            raise KeypointError(f"rig measurements: format {d.get('format')!r} is not {FORMAT!r}")
        if int(d.get("version", VERSION)) != VERSION:
            raise KeypointError(f"rig measurements: version {d.get('version')} is not {VERSION}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names - {"format", "version"})
        if unknown:
            raise KeypointError(f"rig measurements: unknown keys {unknown}; expected {sorted(names)}")
        required = {f.name for f in fields(cls) if f.name not in ("hand_right", "hand_left", "name")}
        missing = sorted(required - set(d))
        if missing:
            raise KeypointError(f"rig measurements: missing keys {missing}")
        return cls(**{k: d[k] for k in names if k in d})


__all__ = ["RigMeasurements"]
