"""The image-warp renderer's keypoint layout (Pose2Img's 122 points) and its joint groups and limbs.

After Balakrishnan et al., "Synthesizing Images of Humans in Unseen Poses" (CVPR 2018), as SDT's companion code
Pose2Img lays it out (``shared/notes/sdt_reference.md`` §5). The renderer works in image pixels (x right, y down)
with the neck kept: the 121 take points plus the neck at index 1.

===========  ==========================================================================
122 index    content
===========  ==========================================================================
0            nose
1            neck
2, 3, 4      right shoulder, elbow, wrist
5, 6, 7      left shoulder, elbow, wrist
8, 9         right eye, left eye
10-79        face-70 (point f is 10 + f)
80-100       left hand-21 (point h is 80 + h)
101-121      right hand-21 (point h is 101 + h)
===========  ==========================================================================

The reference's sizes (Gaussian widths, mask widths) are pixels of a 640-px crop of 720p video of a speaker whose
shoulders are about 331 px apart; :func:`person_scale` rescales them to the person at hand.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from .. import keypoints as kp
from ..errors import KeypointError

NUM_JOINTS: Final = 122
NECK: Final = 1
R_SHOULDER: Final = 2
L_SHOULDER: Final = 5
FACE_OFFSET: Final = 10
LEFT_HAND_OFFSET: Final = 80
RIGHT_HAND_OFFSET: Final = 101

# OpenPose-137 index of each of the 122 points: 0-7 body with the neck, 15/16 eyes, 25-136 face and hands.
FROM_137: Final = (0, 1, 2, 3, 4, 5, 6, 7, 15, 16, *range(25, 137))

REFERENCE_SHOULDER_PX: Final = 331.085  # Oliver's raw shoulder width, the scale the reference's sizes are for


def _face(*ranges: range) -> tuple[int, ...]:
    return tuple(FACE_OFFSET + f for r in ranges for f in r)


# The 13 heatmap channels: seven body joints, then face and hand clusters.
# The reference lists the brows and eyes as 122 indices 28-35 and 47-56 (one point short at each end of both
# groups); here the whole brows (face 17-26) and eyes (face 36-47) are in the channel, with the pupils.
JOINT_GROUPS: Final = (
    (1,), (2,), (3,), (4,), (5,), (6,), (7,),
    _face(range(0, 17)),  # jaw
    (8, 9, *_face(range(17, 27), range(36, 48), range(68, 70))),  # eyes, brows, pupils
    _face(range(27, 36)),  # nose
    _face(range(48, 68)),  # mouth
    tuple(range(RIGHT_HAND_OFFSET, RIGHT_HAND_OFFSET + 21)),
    tuple(range(LEFT_HAND_OFFSET, LEFT_HAND_OFFSET + 21)),
)
GROUP_SIGMAS: Final = (10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 4.0, 2.0, 3.0, 2.0, 4.0, 4.0)  # px, reference scale
NUM_GROUPS: Final = len(JOINT_GROUPS)

# The 8 limbs, each a rigid layer with its own similarity transform. The mask prior's axis runs from the limb's
# first point to its second; for the hands the reference's first two points are the wrist and the thumb's base,
# which points the narrow mask across the palm, so here a hand's axis runs from the wrist to the middle finger's
# base (hand point 9) instead, listed second.
LIMB_NAMES: Final = ("head", "torso", "right upper arm", "right forearm", "left upper arm", "left forearm",
                     "right hand", "left hand")


def _hand(offset: int) -> tuple[int, ...]:
    return (offset, offset + 9, *(offset + h for h in range(1, 21) if h != 9))


LIMBS: Final = (
    (0, 8, 9),
    (1, 2, 5),
    (2, 3),
    (3, 4),
    (5, 6),
    (6, 7),
    _hand(RIGHT_HAND_OFFSET),
    _hand(LEFT_HAND_OFFSET),
)
LIMB_SIGMA_PERP: Final = (35.0, 25.0, 25.0, 20.0, 25.0, 20.0, 10.0, 10.0)  # px across the axis, reference scale
NUM_LIMBS: Final = len(LIMBS)
# The order the coarse warp paints the layers in: torso first, hands last (on top).
PAINT_ORDER: Final = (1, 0, 2, 4, 3, 5, 6, 7)


def from_openpose137(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """OpenPose-137 ``(..., 137, 3)`` (x, y, confidence) or ``(..., 3, 137)`` -> points ``(..., 122, 2)``, valid.

    A point is valid when its confidence is positive and it is finite (MediaPipe's undetected points are
    ``(0, 0, 0)``, as OpenPose's are).
    """
    pose = np.asarray(pose, np.float64)
    if pose.shape[-2:] == (3, kp.NUM_OPENPOSE_POINTS):
        pose = np.swapaxes(pose, -1, -2)
    if pose.shape[-2:] != (kp.NUM_OPENPOSE_POINTS, 3):
        raise KeypointError(f"OpenPose keypoints: expected shape (..., 137, 3) or (..., 3, 137), got {pose.shape}")
    picked = pose[..., FROM_137, :]
    valid = (picked[..., 2] > 0) & np.isfinite(picked).all(axis=-1)
    return np.where(valid[..., None], picked[..., :2], 0.0), valid


def from_take(points121: np.ndarray, neck: np.ndarray, scale: float) -> np.ndarray:
    """Neck-relative take points ``(..., 121, 2)`` -> image pixels ``(..., 122, 2)``: ``neck + scale * p``."""
    points121 = np.asarray(points121, np.float64)
    if points121.shape[-2:] != (kp.NUM_POINTS, 2):
        raise KeypointError(f"take keypoints: expected shape (..., 121, 2), got {points121.shape}")
    neck_row = np.zeros((*points121.shape[:-2], 1, 2))
    # 122 order: the nose (121 #0), the neck (the origin), then 121 #1-120 unchanged
    with_neck = np.concatenate([points121[..., :1, :], neck_row, points121[..., 1:, :]], axis=-2)
    return np.asarray(neck, np.float64) + scale * with_neck


def shoulder_width(points: np.ndarray) -> np.ndarray:
    """Distance between the shoulders of ``(..., 122, 2)`` points -> ``(...)``."""
    points = np.asarray(points, np.float64)
    return np.linalg.norm(points[..., R_SHOULDER, :] - points[..., L_SHOULDER, :], axis=-1)


def person_scale(points: np.ndarray, valid: np.ndarray) -> float:
    """The reference's sizes -> this person's: shoulder width / 331 px (from the frames with both shoulders)."""
    both = np.asarray(valid)[..., R_SHOULDER] & np.asarray(valid)[..., L_SHOULDER]
    widths = shoulder_width(points)[both]
    if widths.size == 0 or not np.median(widths) > 1.0:
        raise KeypointError("the keypoints show no two shoulders: the renderer needs them for the person's scale")
    return float(np.median(widths) / REFERENCE_SHOULDER_PX)
