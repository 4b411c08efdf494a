"""Upper-body lean and twist from the shoulder points, relative to the take's neutral posture.

The keypoints are neck-relative, so the only trunk evidence is where the two shoulders sit around the 2-D neck.
The chest is modelled as a rigid triangle: the shoulder joints on a line, and the 2-D neck point
:data:`NECK_DEPTH` shoulder widths *in front of* that line (OpenPose's neck lies near the suprasternal notch, a few
centimetres ahead of the glenohumeral joints). Under orthographic projection, with ``R = Rz(yaw) Rx(pitch) Ry(roll)``
(the head's convention, :mod:`.rotations`):

* **roll** (lateral bend, top toward the character's left = +): the shoulder line turns on the image. Part of a
  tilted shoulder line is a shrug of one clavicle, not a bend of the spine, so the chest takes
  :data:`ROLL_SHARE` of the tilt; the add-on aims the clavicles at the lifted shoulders for the rest.
* **yaw** (twist toward the character's left = +): the neck point, in front of the shoulder line, swings toward
  image +x by ``NECK_DEPTH · width · sin(yaw)``, so the shoulder midpoint moves the other way.
* **pitch** (lean forward = +): the neck point drops by ``NECK_DEPTH · width · sin(pitch)``, so the shoulder
  midpoint rises on the image. A shrug of both shoulders reads the same way; the limit keeps that small.

The roll's own shift of the midpoint (the neck sits above the shoulder line too) is removed before yaw and pitch
are read, so a roll does not leak into them. Every angle is taken relative to the take's median (a speaker who
always stands turned is not turned), smoothed with an extra zero-phase Gaussian of :data:`TORSO_SIGMA_S` (the
trunk is heavy and moves slower than the hands), scaled by ``strength`` and clamped to :data:`TORSO_LIMITS_DEG`,
well inside the thoracolumbar range of motion.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from ..keypoints import L_SHOULDER, R_SHOULDER
from .smoothing import smooth_seconds

NECK_DEPTH: Final = 0.15  # forward offset of the 2-D neck point from the shoulder line, in shoulder widths
ROLL_SHARE: Final = 0.5  # share of the shoulder-line tilt carried by the spine (the clavicles take the rest)
TORSO_SIGMA_S: Final = 0.15  # seconds: extra smoothing of the trunk angles
TORSO_LIMITS_DEG: Final = (15.0, 10.0, 12.0)  # |yaw|, |pitch|, |roll|


def shoulder_frame(keypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(tilt (F,) radians, width (F,) px, shoulder midpoint (F, 2) px relative to the 2-D neck)``.

    ``tilt > 0`` means the left shoulder (image right) is lower on the image.
    """
    kp = np.asarray(keypoints, np.float64)
    d = kp[:, L_SHOULDER] - kp[:, R_SHOULDER]  # (F, 2)
    tilt = np.arctan2(d[:, 1], d[:, 0])
    return tilt, np.linalg.norm(d, axis=-1), 0.5 * (kp[:, L_SHOULDER] + kp[:, R_SHOULDER])


def torso_angles(keypoints: np.ndarray, fps: float) -> np.ndarray:
    """``(F, 3)`` (yaw, pitch, roll) radians of the chest relative to the take's neutral posture, smoothed.

    Not yet scaled by strength or clamped (:func:`clamp_torso`). With ``d`` the neck's depth in front of the
    shoulder line and ``h`` its (median) height above it, the neck sits ``h·sin(roll) + d·sin(yaw)`` beside and
    ``h·cos(roll) − d·sin(pitch)`` above the shoulder midpoint on the image, so the roll's share of the
    midpoint's shift is removed before yaw and pitch are read.
    """
    tilt, width, mid = shoulder_frame(keypoints)
    depth = NECK_DEPTH * max(float(np.median(width)), 1e-9)
    height = float(np.median(mid[:, 1]))  # px the neck sits above the shoulder midpoint (image y is down)
    d_tilt = tilt - np.median(tilt)
    off = mid - np.median(mid, axis=0)
    yaw = np.arcsin(np.clip((-off[:, 0] - height * np.sin(d_tilt)) / depth, -1.0, 1.0))
    pitch = np.arcsin(np.clip((height * np.cos(d_tilt) - mid[:, 1]) / depth, -1.0, 1.0))
    pitch -= np.median(pitch)
    roll = ROLL_SHARE * d_tilt
    return smooth_seconds(np.stack([yaw, pitch, roll], axis=-1), fps, TORSO_SIGMA_S)


def clamp_torso(euler: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clamp ``(F, 3)`` yaw/pitch/roll to :data:`TORSO_LIMITS_DEG`: ``(clamped, was_clamped (F, 3) bool)``."""
    lim = np.deg2rad(np.asarray(TORSO_LIMITS_DEG))
    out = np.clip(euler, -lim, lim)
    return out, out != euler


__all__ = ["NECK_DEPTH", "ROLL_SHARE", "TORSO_LIMITS_DEG", "TORSO_SIGMA_S", "clamp_torso", "shoulder_frame",
           "torso_angles"]
