"""Resample a :class:`~.take.LiftedTake` to the scene's frame rate (e.g. 15 -> 24 or 30 fps).

Output frame ``k`` shows time ``k / to_fps``, read at source position ``u = k · from_fps / to_fps`` (clamped to
the last source frame), so timing is exact and the first output frame is the first source frame. The frame count is
``round(duration · to_fps)`` with ``duration = frames / from_fps``; when up-sampling by 1.5× or more (15 -> 24,
15 -> 30) the last output frame lies at or after the last source frame's time and therefore equals it.

* positions: linear, then each arm segment is renormalised to the rig's length (a straight lerp between two
  frames would shorten the arm slightly); the pole keeps its distance from the elbow;
* head and torso: quaternion slerp, Euler angles re-derived from it (so both stay consistent);
* jaw, finger curls, eyelids, brows: linear; depth signs: nearest frame.

Down-sampling applies no extra low-pass filter; the lift's ``smoothing`` is what limits aliasing.
"""

from __future__ import annotations

import numpy as np

from ..errors import KeypointError
from .inputs import check_fps
from .rotations import continuous_quaternions, matrix_to_euler, quaternion_to_matrix, slerp
from .take import LiftedTake


def _lerp(x: np.ndarray, i0: np.ndarray, i1: np.ndarray, w: np.ndarray) -> np.ndarray:
    w = w.reshape(-1, *([1] * (x.ndim - 1)))
    return (1.0 - w) * x[i0] + w * x[i1]


def _renormalise(v: np.ndarray, length: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Vectors ``(N, 2, 3)`` scaled to ``length (2,)`` per side; near-zero vectors take ``fallback``'s direction."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    v = np.where(n > 1e-12, v, fallback)
    return v * (length[None, :, None] / np.linalg.norm(v, axis=-1, keepdims=True))


def resample(lifted: LiftedTake, from_fps: float | None, to_fps: float) -> LiftedTake:
    """Every track of ``lifted`` at ``to_fps``.

    Args:
        lifted: the take to resample.
        from_fps: its frame rate; must equal ``lifted.fps`` (or None for "use ``lifted.fps``").
        to_fps: the target frame rate (> 0).

    Returns:
        A new :class:`LiftedTake` with ``round(duration · to_fps)`` frames (at least 1) at ``to_fps``.
    """
    to_fps = check_fps(to_fps, "to_fps")
    src = lifted.fps if from_fps is None else check_fps(from_fps, "from_fps")
    if abs(src - lifted.fps) > 1e-9 * lifted.fps:
        raise KeypointError(f"from_fps {src} does not match the lifted take's fps {lifted.fps}")
    n_src = lifted.num_frames
    n_out = max(1, round(n_src / src * to_fps))
    u = np.minimum(np.arange(n_out) * (src / to_fps), n_src - 1)
    i0 = np.floor(u).astype(np.int64)
    i1 = np.minimum(i0 + 1, n_src - 1)
    w = u - i0
    nearest = np.minimum(np.rint(u).astype(np.int64), n_src - 1)

    rig = lifted.rig
    shoulder = _lerp(lifted.shoulder, i0, i1, w)
    upper = _lerp(lifted.elbow - lifted.shoulder, i0, i1, w)
    elbow = shoulder + _renormalise(upper, rig.upper_arms, (lifted.elbow - lifted.shoulder)[i0])
    fore = _lerp(lifted.wrist - lifted.elbow, i0, i1, w)
    wrist = elbow + _renormalise(fore, rig.forearms, (lifted.wrist - lifted.elbow)[i0])
    pole_dir = _lerp(lifted.elbow_pole - lifted.elbow, i0, i1, w)
    pole_len = np.linalg.norm((lifted.elbow_pole - lifted.elbow)[i0], axis=-1, keepdims=True)
    pole_dir = pole_dir / np.maximum(np.linalg.norm(pole_dir, axis=-1, keepdims=True), 1e-12)
    elbow_pole = elbow + pole_dir * pole_len

    quat = continuous_quaternions(slerp(lifted.head_quaternion[i0], lifted.head_quaternion[i1], w))
    head = matrix_to_euler(quaternion_to_matrix(quat))
    torso_q = torso = None
    if lifted.torso_quaternion is not None:
        torso_q = continuous_quaternions(slerp(lifted.torso_quaternion[i0], lifted.torso_quaternion[i1], w))
        torso = matrix_to_euler(quaternion_to_matrix(torso_q))

    def opt(x: np.ndarray | None) -> np.ndarray | None:
        return None if x is None else _lerp(x, i0, i1, w)

    info = dict(lifted.info)
    info["resampled_from"] = {"fps": src, "frames": n_src}
    out = LiftedTake(fps=to_fps, rig=rig, shoulder=shoulder, elbow=elbow, wrist=wrist, elbow_pole=elbow_pole,
                     head_rotation=head, head_quaternion=quat, jaw=_lerp(lifted.jaw, i0, i1, w),
                     finger_curl=_lerp(lifted.finger_curl, i0, i1, w), eyelids=opt(lifted.eyelids),
                     brows=opt(lifted.brows), arm_depth_sign=lifted.arm_depth_sign[nearest].copy(),
                     torso_rotation=torso, torso_quaternion=torso_q,
                     clamped_frames=dict(lifted.clamped_frames), info=info)
    out.check()
    return out


__all__ = ["resample"]
