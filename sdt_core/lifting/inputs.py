"""Input checks and missing-point filling for lifting: every bad input raises :class:`KeypointError` naming it."""

from __future__ import annotations

import math

import numpy as np

from ..errors import KeypointError
from ..keypoints import (
    FACE_OFFSET,
    L_ELBOW,
    L_EYE,
    L_SHOULDER,
    L_WRIST,
    LEFT_HAND,
    NOSE,
    NUM_POINTS,
    R_ELBOW,
    R_EYE,
    R_SHOULDER,
    R_WRIST,
    RIGHT_HAND,
)

_BODY_NAMES = {NOSE: "nose", R_SHOULDER: "right shoulder", R_ELBOW: "right elbow", R_WRIST: "right wrist",
               L_SHOULDER: "left shoulder", L_ELBOW: "left elbow", L_WRIST: "left wrist", R_EYE: "right eye",
               L_EYE: "left eye"}


def point_name(i: int) -> str:
    """Human name of a 121-layout index, e.g. ``"point 39 (face-70 #30)"``."""
    if i in _BODY_NAMES:
        return f"point {i} ({_BODY_NAMES[i]})"
    if i in RIGHT_HAND:
        return f"point {i} (right hand #{i - RIGHT_HAND[0]})"
    if i in LEFT_HAND:
        return f"point {i} (left hand #{i - LEFT_HAND[0]})"
    return f"point {i} (face-70 #{i - FACE_OFFSET})"


def check_keypoints(keypoints: np.ndarray) -> np.ndarray:
    """``(F, 121, 2)`` finite keypoints with F >= 1 -> float64 copy, or :class:`KeypointError`."""
    kp = np.asarray(keypoints)
    if kp.ndim != 3 or kp.shape[1:] != (NUM_POINTS, 2) or kp.shape[0] < 1:
        raise KeypointError(f"keypoints: expected shape (frames >= 1, {NUM_POINTS}, 2), got {kp.shape}")
    if not np.issubdtype(kp.dtype, np.number):
        raise KeypointError(f"keypoints must be numeric, got dtype {kp.dtype}")
    kp = kp.astype(np.float64)
    bad = ~np.isfinite(kp)
    if bad.any():
        f, p, _ = np.argwhere(bad)[0]
        raise KeypointError(f"keypoints contain {int(bad.sum())} non-finite (NaN/inf) values, the first at frame "
                            f"{f}, {point_name(int(p))}; mark missing points with `valid` instead")
    return kp


def check_fps(fps: float, label: str = "fps") -> float:
    """``fps`` as a positive finite float, or :class:`KeypointError`."""
    try:
        v = float(fps)
    except (TypeError, ValueError) as exc:
        raise KeypointError(f"{label} must be a positive number, got {fps!r}") from exc
    if not (math.isfinite(v) and v > 0.0):
        raise KeypointError(f"{label} must be positive and finite, got {v}")
    return v


def check_strength(strength: float) -> float:
    """``strength`` as a finite float >= 0 (1 = as generated), or :class:`KeypointError`."""
    try:
        v = float(strength)
    except (TypeError, ValueError) as exc:
        raise KeypointError(f"strength must be a number >= 0, got {strength!r}") from exc
    if not (math.isfinite(v) and v >= 0.0):
        raise KeypointError(f"strength must be finite and >= 0 (1 = motion as generated), got {v}")
    return v


def interpolate_invalid(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Fill frames where ``valid`` is False by linear interpolation in time (held at the ends).

    Args:
        values: ``(F, ...)``.
        valid: ``(F,)`` bool; at least one True.

    Returns:
        ``(F, ...)`` float64 copy.
    """
    values = np.array(values, np.float64, copy=True)
    valid = np.asarray(valid, bool)
    if valid.all():
        return values
    t = np.arange(len(values))
    flat = values.reshape(len(values), -1)
    for c in range(flat.shape[1]):
        flat[~valid, c] = np.interp(t[~valid], t[valid], flat[valid, c])
    return flat.reshape(values.shape)


def fill_missing(keypoints: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Replace missing points by interpolating each point over time from the frames where it is valid.

    Args:
        keypoints: ``(F, 121, 2)`` finite pixels (missing points may hold anything finite, e.g. OpenPose's zeros).
        valid: ``(F, 121)`` bool or confidences (``> 0`` counts as valid), or None (all valid).

    Returns:
        ``(keypoints (F, 121, 2), valid (F, 121) bool)``. A hand point never valid in the whole take is placed on
        its wrist (the hand then reads as missing and its fingers stay straight); any other point never valid
        raises :class:`KeypointError`.
    """
    kp = check_keypoints(keypoints)
    if valid is None:
        return kp, np.ones(kp.shape[:2], bool)
    v = np.asarray(valid)
    if v.shape != kp.shape[:2]:
        raise KeypointError(f"valid: expected shape {kp.shape[:2]} (frames, points), got {v.shape}")
    v = np.asarray(np.nan_to_num(v.astype(np.float64), nan=0.0) > 0.0)
    for p in np.flatnonzero(~v.any(axis=0)):
        if p in RIGHT_HAND or p in LEFT_HAND:
            continue
        raise KeypointError(f"{point_name(int(p))} is missing in every frame; lifting needs it at least once")
    out = kp.copy()
    for p in range(NUM_POINTS):
        if v[:, p].all():
            continue
        if v[:, p].any():
            out[:, p] = interpolate_invalid(kp[:, p], v[:, p])
    for hand, wrist in ((RIGHT_HAND, R_WRIST), (LEFT_HAND, L_WRIST)):
        never = [p for p in hand if not v[:, p].any()]
        if never:
            out[:, never] = out[:, wrist : wrist + 1]
    return out, v


__all__ = ["check_fps", "check_keypoints", "check_strength", "fill_missing", "interpolate_invalid", "point_name"]
