"""Kinematics of the procedural speaker: minimum-jerk via-point tracks, a constant-length arm chain, a 3-D hand
and a 3-D rigid head, all projected orthographically onto the image.

Nothing here moves a keypoint freely. Wrist targets follow minimum-jerk segments between via-points, the straight,
bell-shaped-velocity hand paths of point-to-point arm movements (Flash & Hogan 1985); the elbow and the wrist come
from a two-link chain whose segment lengths are fixed; the 21 hand points are a 3-D hand model (the lifting's
:func:`~sdt_core.lifting.hands.synthesize_hand`) posed by finger flexions and a wrist rotation; the face is a
rigid 3-D point set turned by yaw, pitch and roll.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np

from ..lifting.hands import synthesize_hand

# ---------------------------------------------------------------------------------------------------------------
# Minimum-jerk via-point tracks


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk blend ``10 s³ − 15 s⁴ + 6 s⁵`` of ``s`` clipped to [0, 1] (zero velocity and acceleration
    at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class ViaTrack:
    """A piecewise minimum-jerk trajectory of a ``D``-vector through timed via-points.

    Between consecutive via-points the value moves along a minimum-jerk blend; equal consecutive values are a
    hold. Before the first and after the last via-point the value is constant.
    """

    start: np.ndarray
    times: list[float] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.start = np.asarray(self.start, np.float64)
        if not self.times:
            self.times, self.values = [-1e9], [self.start.copy()]

    @property
    def last_time(self) -> float:
        return self.times[-1]

    @property
    def last_value(self) -> np.ndarray:
        return self.values[-1]

    def move(self, t_start: float, t_end: float, value: np.ndarray) -> None:
        """Hold the current value until ``t_start`` (if later than the last via-point), then move to ``value``
        by ``t_end``. ``t_start`` earlier than the last via-point starts the move there instead."""
        t_start = max(t_start, self.last_time)
        if t_end <= t_start:
            raise ValueError(f"a move must end after it starts: {t_start} -> {t_end}")
        if t_start > self.last_time:
            self.times.append(t_start)
            self.values.append(self.last_value.copy())
        self.times.append(t_end)
        self.values.append(np.asarray(value, np.float64))

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Values ``(len(t), D)`` at times ``t`` (seconds)."""
        times = np.asarray(self.times)
        vals = np.stack(self.values)
        j = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        nxt = np.minimum(j + 1, len(times) - 1)
        span = np.maximum(times[nxt] - times[j], 1e-9)
        s = np.where(nxt > j, minimum_jerk((t - times[j]) / span), 0.0)
        return vals[j] + (vals[nxt] - vals[j]) * s[:, None]


# ---------------------------------------------------------------------------------------------------------------
# The arm: a planar two-link chain with constant segment lengths


def _soft_clamp(r: np.ndarray, lo: float, hi: float, knee: float) -> np.ndarray:
    """Identity on ``[lo + knee, hi - knee]``, exponential approach to ``lo`` and ``hi`` outside (C¹)."""
    out = r.copy()
    over = r > hi - knee
    out[over] = hi - knee * np.exp(-(r[over] - (hi - knee)) / knee)
    under = r < lo + knee
    out[under] = lo + knee * np.exp((r[under] - (lo + knee)) / knee)
    return out


def two_link_ik(shoulder: np.ndarray, target: np.ndarray, upper: float, fore: float,
                side: float) -> tuple[np.ndarray, np.ndarray]:
    """Planar 2-link IK: ``(elbow, wrist)`` each ``(n, 2)`` for shoulders and wrist targets ``(n, 2)``.

    The shoulder-wrist distance is soft-clamped into the reachable annulus (never fully straight or folded),
    so the wrist may stop short of the target. The elbow bends outwards (``side`` = outward x sign: the elbow
    lies on the outer side of the shoulder-wrist line). Both segment lengths are exact.
    """
    d = target - shoulder
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    total = upper + fore
    lo, hi = abs(upper - fore) + 0.04 * total, total - 0.04 * total
    rc = _soft_clamp(r, lo, hi, 0.08 * total)
    unit = d / r[:, None]
    wrist = shoulder + unit * rc[:, None]
    cos_a = np.clip((upper * upper + rc * rc - fore * fore) / (2.0 * upper * rc), -1.0, 1.0)
    theta = np.arctan2(unit[:, 1], unit[:, 0]) - side * np.arccos(cos_a)
    elbow = shoulder + upper * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return elbow, wrist


def rotate_2d(points: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate ``(n, ..., 2)`` points by ``angle (n,)`` radians (image axes: positive = clockwise on screen)."""
    shape = (-1,) + (1,) * (points.ndim - 2)
    c, s = np.cos(angle).reshape(shape), np.sin(angle).reshape(shape)
    x, y = points[..., 0], points[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


# ---------------------------------------------------------------------------------------------------------------
# The hand: finger flexions and a wrist rotation on the lifting's 3-D hand model

# A hand shape vector: MCP and PIP flexion of index, middle, ring, pinky (radians, 8 values), thumb CMC curl
# (radians), palm roll ρ (0 = palm down, π/2 = palm facing the body's midline, π = palm up), pitch α of the
# fingers toward the camera (radians) and wrist deviation β from the forearm's image direction (radians,
# positive = outwards).
SHAPE_SIZE: Final = 12
ROLL, PITCH, DEVIATION = 9, 10, 11


def shape_vector(fingers: tuple[float, float], thumb: float, roll: float, pitch: float, deviation: float, *,
                 index: tuple[float, float] | None = None) -> np.ndarray:
    """A hand shape: all four fingers at ``fingers = (MCP, PIP)`` (the index at ``index`` when given)."""
    idx = fingers if index is None else index
    return np.array([*idx, *fingers, *fingers, *fingers, thumb, roll, pitch, deviation], np.float64)


def hand_rotation(direction: np.ndarray, roll: np.ndarray, pitch: np.ndarray, side: float) -> np.ndarray:
    """Camera-from-hand rotations ``(n, 3, 3)``: the hand's distal axis along the image angle ``direction (n,)``
    tilted ``pitch`` toward the camera, the palm rolled ``roll`` from facing down toward the midline.

    Columns are the hand frame's radial, distal and palmar axes in camera axes (x right, y down, z away), as
    :func:`~sdt_core.lifting.hands.synthesize_hand` expects; ``side`` is the hand's outward x sign.
    """
    distal = np.stack([np.cos(direction) * np.cos(pitch), np.sin(direction) * np.cos(pitch), -np.sin(pitch)], -1)
    down = np.array([0.0, 1.0, 0.0]) - distal * distal[:, 1:2]
    down_norm = np.linalg.norm(down, axis=-1, keepdims=True)
    # A hand pointing straight down has no "down" across it: fall back to the body's forward direction.
    forward = np.array([0.0, 0.0, -1.0]) - distal * distal[:, 2:3]
    down = np.where(down_norm > 1e-3, down / np.maximum(down_norm, 1e-9),
                    forward / np.maximum(np.linalg.norm(forward, axis=-1, keepdims=True), 1e-9))
    medial = np.cross(distal, down) * -side  # toward the body's midline: +x for the right hand (image left)
    palmar = np.cos(roll)[:, None] * down + np.sin(roll)[:, None] * medial
    radial = np.cross(distal, palmar)
    return np.stack([radial, distal, palmar], axis=-1)


def pose_hand(shape: np.ndarray, forearm_angle: np.ndarray, wrist: np.ndarray, palm_px: float,
              side: float) -> np.ndarray:
    """The 21 hand points ``(n, 21, 2)`` for shape vectors ``(n, 12)`` at the wrists ``(n, 2)``.

    ``forearm_angle`` is the image angle of the elbow→wrist direction; the hand continues it, deviated by β.
    """
    n = shape.shape[0]
    curl = np.zeros((n, 5, 3))
    curl[:, 0, 0] = shape[:, 8]
    for k in range(4):
        curl[:, k + 1, 0] = shape[:, 2 * k]
        curl[:, k + 1, 1] = shape[:, 2 * k + 1]
    direction = forearm_angle + side * shape[:, DEVIATION]
    rot = hand_rotation(direction, shape[:, ROLL], shape[:, PITCH], side)
    return synthesize_hand(curl, rot, palm_px, wrist, left=side > 0)


# ---------------------------------------------------------------------------------------------------------------
# The head: a rigid 3-D point set


def head_depths(points: np.ndarray, nose_tip: np.ndarray, half_width: float) -> np.ndarray:
    """Depth (camera z, negative = toward the camera) of face points ``(k, 2)`` relative to the rotation centre.

    The face is an elliptic cylinder of half-width ``half_width`` whose front lies ``0.95 · half_width`` in front
    of the centre, with the nose standing out by up to ``0.35 · half_width`` near the nose tip.
    """
    dx = (points[:, 0] - nose_tip[0]) / half_width
    front = 0.95 * half_width * np.sqrt(np.clip(1.0 - dx * dx, 0.05, 1.0))
    near_nose = np.exp(-0.5 * (np.linalg.norm(points - nose_tip, axis=-1) / (0.25 * half_width)) ** 2)
    return -(front + 0.35 * half_width * near_nose)


def rotate_head(points: np.ndarray, depth: np.ndarray, pivot: np.ndarray, yaw: np.ndarray, pitch: np.ndarray,
                roll: np.ndarray) -> np.ndarray:
    """Rigidly rotate 3-D head points (image ``points (k, 2)`` with ``depth (k,)``) about ``pivot (2,)``.

    ``yaw`` turns the face toward the image right for positive angles, ``pitch`` nods the chin down, ``roll``
    tilts clockwise on screen; all ``(n,)`` radians. Returns ``(n, k, 2)`` projected points.
    """
    p = np.concatenate([points - pivot, depth[:, None]], axis=-1)  # (k, 3)
    cy, sy = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    cp, sp = np.cos(pitch)[:, None], np.sin(pitch)[:, None]
    x, y, z = p[None, :, 0], p[None, :, 1], p[None, :, 2]
    # yaw about the vertical axis: a point in front (z < 0) moves toward +x for yaw > 0
    x1, z1 = cy * x - sy * z, sy * x + cy * z
    # pitch about the horizontal axis: a point in front moves down (+y) for pitch > 0
    y2 = cp * y - sp * z1
    xy = np.stack([x1, y2], axis=-1)
    return rotate_2d(xy, roll) + pivot


__all__ = ["SHAPE_SIZE", "ViaTrack", "hand_rotation", "head_depths", "minimum_jerk", "pose_hand", "rotate_2d",
           "rotate_head", "shape_vector", "two_link_ik"]
