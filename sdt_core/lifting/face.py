"""Face signals: jaw opening from the inner lips, eyelid closure (eye aspect ratio), brow raise.

Every distance is divided by the per-frame face scale (pixels per head unit, from the head fit; 1 head unit = the
outer-eye-corner width, about 90 mm), so the signals do not depend on the speaker's size in the image.

* Jaw: the inner-lip gap ``g`` (121 points 75 − 71) in head units maps linearly to a rotation,
  ``jaw = clip((g − JAW_CLOSED_GAP) / JAW_RADIUS, 0, JAW_MAX)`` radians: a gap opens by about ``radius × angle``
  when the jaw turns about the temporomandibular joint, and the lower incisors and lip sit roughly one head unit
  (~90 mm) from that joint. 0 = closed (rest), the maximum is reached at a gap of ~0.46 head units (~41 mm).
  Being linear between the clamps, the jaw angle correlates with the lip gap almost perfectly (Pearson > 0.99 on
  the benchmark speaker).
* Eyelids: eye aspect ratio ``EAR = (|p2 − p6| + |p3 − p5|) / (2 |p1 − p4|)`` (Soukupová & Čech, "Real-Time Eye
  Blink Detection using Facial Landmarks", CVWW 2016) per eye; closure ``= clip((open − EAR) / (open − closed), 0,
  1)`` with ``open`` the take's :data:`EYE_OPEN_PERCENTILE` th percentile of the EAR (eyes are open most of the
  time) and ``closed = EYE_CLOSED_RATIO × open``. 0 = as open as usual, 1 = shut. EAR grows when the head turns
  (the eye narrows), so a strong yaw reads as slightly wider eyes.
* Brows: brow-centre height above the eye centre (perpendicular to the eye line), head units, minus the take's
  median, over :data:`BROW_RANGE`, clipped to [0, 1] (0 = at or below the usual height, 1 = raised ~9 mm).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from ..keypoints import FACE_L_BROW, FACE_L_EYE, FACE_OFFSET, FACE_R_BROW, FACE_R_EYE, LOWER_LIP_INNER, UPPER_LIP_INNER

JAW_MAX_DEG: Final = 25.0
JAW_CLOSED_GAP: Final = 0.02  # head units (~2 mm): keypoint noise of closed lips
JAW_RADIUS: Final = 1.0  # head units from the jaw joint to the lower lip
EYE_OPEN_PERCENTILE: Final = 70.0
EYE_CLOSED_RATIO: Final = 0.2  # EAR of a closed eye relative to the open one
BROW_RANGE: Final = 0.1  # head units of brow lift for a full raise


def lip_gap(keypoints: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Inner-lip gap in head units ``(F,)`` from ``(F, 121, 2)`` keypoints and the face scale ``(F,)``."""
    kp = np.asarray(keypoints, np.float64)
    gap_px = np.linalg.norm(kp[:, LOWER_LIP_INNER] - kp[:, UPPER_LIP_INNER], axis=-1)
    return gap_px / np.maximum(scale, 1e-9)


def jaw_angle(gap: np.ndarray) -> np.ndarray:
    """Jaw rotation in radians ``(F,)`` from the lip gap in head units ``(F,)``; 0 = closed."""
    return np.clip((np.asarray(gap, np.float64) - JAW_CLOSED_GAP) / JAW_RADIUS, 0.0, np.deg2rad(JAW_MAX_DEG))


def eye_aspect_ratio(keypoints: np.ndarray) -> np.ndarray:
    """``(F, 2)`` EAR of the right and left eye."""
    kp = np.asarray(keypoints, np.float64)
    out = []
    for eye in (FACE_R_EYE, FACE_L_EYE):
        p = kp[:, [FACE_OFFSET + i for i in eye]]  # (F, 6, 2): corner, upper lid ×2, corner, lower lid ×2
        vertical = np.linalg.norm(p[:, 1] - p[:, 5], axis=-1) + np.linalg.norm(p[:, 2] - p[:, 4], axis=-1)
        width = np.linalg.norm(p[:, 0] - p[:, 3], axis=-1)
        out.append(vertical / np.maximum(2.0 * width, 1e-9))
    return np.stack(out, axis=-1)


def eye_closure(keypoints: np.ndarray) -> np.ndarray:
    """``(F, 2)`` eyelid closure in [0, 1] (right, left); see the module docstring."""
    ear = eye_aspect_ratio(keypoints)
    open_ = np.maximum(np.percentile(ear, EYE_OPEN_PERCENTILE, axis=0), 1e-9)
    closed = EYE_CLOSED_RATIO * open_
    return np.clip((open_ - ear) / (open_ - closed), 0.0, 1.0)


def brow_height(keypoints: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``(F, 2)`` brow height above the eye centre, head units (right, left)."""
    kp = np.asarray(keypoints, np.float64)
    eyes = [kp[:, [FACE_OFFSET + i for i in e]].mean(axis=1) for e in (FACE_R_EYE, FACE_L_EYE)]
    across = eyes[1] - eyes[0]
    across /= np.maximum(np.linalg.norm(across, axis=-1, keepdims=True), 1e-9)
    up = np.stack([across[:, 1], -across[:, 0]], axis=-1)  # the eye line turned by −90° on screen: toward −y
    out = []
    for eye, brow in zip(eyes, (FACE_R_BROW, FACE_L_BROW), strict=True):
        b = kp[:, [FACE_OFFSET + i for i in brow]].mean(axis=1)
        out.append(np.sum((b - eye) * up, axis=-1) / np.maximum(scale, 1e-9))
    return np.stack(out, axis=-1)


def brow_raise(keypoints: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``(F, 2)`` brow raise in [0, 1] (right, left) relative to the take's median height."""
    h = brow_height(keypoints, scale)
    return np.clip((h - np.median(h, axis=0)) / BROW_RANGE, 0.0, 1.0)


__all__ = ["BROW_RANGE", "JAW_MAX_DEG", "brow_height", "brow_raise", "eye_aspect_ratio", "eye_closure",
           "jaw_angle", "lip_gap"]
