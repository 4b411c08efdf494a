"""Posing an arm exactly: a two-bone solve from the posed shoulder to the wrist target, as local rotations to key.

The lifted take gives per-frame wrist targets and elbow poles (:mod:`.arms`); the rig gives a chain from the
shoulder joint (the upper-arm bone's head) through the elbow (the forearm's head) to the wrist (the hand's head).
Bones between those joints (twist and helper bones) are not driven: they ride along. In world turns (armature
space, relative to the rest pose, like :mod:`.posing`):

1. the elbow lies on the circle that the two lengths allow, on the pole's side of the shoulder-wrist line; a wrist
   out of reach is approached along that line (the arm straight);
2. the upper arm's turn ``W_u`` takes the rest frame ``(û₀, d₀)`` to ``(û, d)``: ``û`` along the upper arm, ``d``
   the direction the forearm bends toward (perpendicular to ``û``, away from the pole). ``d₀`` is the rest elbow's
   own bend where it has one, else forward: an elbow flexes the forearm toward the front;
3. the forearm's turn ``W_f`` is the hinge ``W_u f₀ -> f`` on top of ``W_u``, so the forearm never twists.

Local rotations follow ``L = R_rest⁻¹ · (W_parent⁻¹ · W) · R_rest`` with ``R_rest`` the keyed bone's rest rotation.
The solve reaches every reachable target to rounding, with no IK iterations and no pole-angle calibration, and
keeps every bone's length (only rotations are keyed). Pure numpy; quaternions ``(w, x, y, z)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from .posing import quat_conj, quat_mul, quat_rotate, swing
from .rotations import matrix_to_quaternion

MIN_REST_BEND_DEG: Final = 1.0  # a rest elbow bent at least this much defines its own flexion direction
_EPS: Final = 1e-9


@dataclass(frozen=True)
class RestArm:
    """One arm's rest pose (armature space).

    Attributes:
        shoulder, elbow, wrist: ``(3,)`` rest joint positions: heads of the chain's upper-arm, forearm and hand bones.
        upper_rotation, fore_rotation: ``(4,)`` rest rotations of the keyed upper-arm and forearm bones.
        forward: ``(3,)`` the character's forward direction (armature space), for straight rest elbows.
    """

    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    upper_rotation: np.ndarray
    fore_rotation: np.ndarray
    forward: np.ndarray

    @property
    def upper_length(self) -> float:
        return float(np.linalg.norm(self.elbow - self.shoulder))

    @property
    def fore_length(self) -> float:
        return float(np.linalg.norm(self.wrist - self.elbow))

    def flexion(self) -> np.ndarray:
        """``(3,)`` unit rest flexion direction ``d₀``: perpendicular to the upper arm, where the forearm bends to."""
        u = _unit(self.elbow - self.shoulder)
        f = self.wrist - self.elbow
        bend = f - np.dot(f, u) * u
        fwd = self.forward - np.dot(self.forward, u) * u
        if np.linalg.norm(fwd) < 1e-6:  # an upper arm along the forward axis: fall back to the bend or any normal
            fwd = np.cross(u, [0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.cross(u, [1.0, 0.0, 0.0])
        fwd = _unit(fwd)
        angle = np.degrees(np.arctan2(np.linalg.norm(bend), np.dot(f, u)))
        if angle >= MIN_REST_BEND_DEG and np.dot(bend, fwd) > 0.0:
            return _unit(bend)
        return fwd


@dataclass(frozen=True)
class ArmPose:
    """Per-frame results of :func:`pose_arm`.

    Attributes:
        upper_local, fore_local: ``(F, 4)`` local rotations of the keyed upper-arm and forearm bones.
        upper_world, fore_world: ``(F, 4)`` their world turns.
        elbow, wrist: ``(F, 3)`` where the elbow and the wrist land.
        reach: ``(F,)`` the wrist's distance from its target (0 wherever the target is in reach).
    """

    upper_local: np.ndarray
    fore_local: np.ndarray
    upper_world: np.ndarray
    fore_world: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    reach: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)


def _perp(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The part of ``v`` perpendicular to the unit ``axis`` (both ``(..., 3)``)."""
    return v - np.sum(v * axis, axis=-1, keepdims=True) * axis


def _any_normal(axis: np.ndarray) -> np.ndarray:
    """``(F, 3)`` unit vectors perpendicular to unit ``axis`` (for degenerate frames only)."""
    ref = np.where(np.abs(axis[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    return _unit(np.cross(axis, ref))


def elbow_positions(shoulder: np.ndarray, wrist: np.ndarray, pole: np.ndarray, upper: float,
                    fore: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two-bone solve: ``(elbow (F, 3), reached wrist (F, 3), bend side n (F, 3))``.

    ``n`` is the unit direction from the shoulder-wrist line toward the elbow (toward the pole).
    """
    r = wrist - shoulder
    dist = np.linalg.norm(r, axis=-1)
    r_hat = np.where(dist[:, None] > _EPS, r / np.maximum(dist, _EPS)[:, None], _any_normal(_unit(pole - shoulder)))
    lo, hi = abs(upper - fore), upper + fore
    d = np.clip(dist, lo + _EPS * hi, hi * (1.0 - 1e-12))
    n = _perp(pole - shoulder, r_hat)
    bad = np.linalg.norm(n, axis=-1) < _EPS * hi
    n = np.where(bad[:, None], _any_normal(r_hat), _unit(n))
    a = (upper * upper - fore * fore + d * d) / (2.0 * d)
    h = np.sqrt(np.maximum(upper * upper - a * a, 0.0))
    elbow = shoulder + a[:, None] * r_hat + h[:, None] * n
    return elbow, shoulder + d[:, None] * r_hat, n


def _frame(u: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation matrices with columns ``(u, d, u × d)`` (``u``, ``d`` unit and perpendicular)."""
    return np.stack([u, d, np.cross(u, d)], axis=-1)


def pose_arm(rest: RestArm, shoulder: np.ndarray, parent_turn: np.ndarray, wrist: np.ndarray,
             pole: np.ndarray) -> ArmPose:
    """Rotations that put the arm's wrist on ``wrist`` from the posed ``shoulder``, bending toward ``pole``.

    Args:
        rest: the arm's rest pose.
        shoulder: ``(F, 3)`` where the upper arm's head is (posed trunk and clavicle).
        parent_turn: ``(F, 4)`` world turn of the upper-arm bone's parent (the bones between stay at rest).
        wrist: ``(F, 3)`` wrist targets. ``pole``: ``(F, 3)`` elbow pole targets.
    """
    l1, l2 = rest.upper_length, rest.fore_length
    elbow, reached, n = elbow_positions(shoulder, wrist, pole, l1, l2)
    u = _unit(elbow - shoulder)
    d = _unit(_perp(-n, u))
    u0 = _unit(rest.elbow - rest.shoulder)
    d0 = rest.flexion()
    upper_world = matrix_to_quaternion(_frame(u, d) @ _frame(u0, d0).T)
    f0 = quat_rotate(upper_world, np.broadcast_to(rest.wrist - rest.elbow, u.shape))
    hinge = swing(f0, reached - elbow, np.pi)
    fore_world = quat_mul(hinge, upper_world)
    ru, rf = np.asarray(rest.upper_rotation, np.float64), np.asarray(rest.fore_rotation, np.float64)
    upper_local = quat_mul(quat_mul(quat_conj(ru), quat_mul(quat_conj(parent_turn), upper_world)), ru)
    fore_local = quat_mul(quat_mul(quat_conj(rf), quat_mul(quat_conj(upper_world), fore_world)), rf)
    return ArmPose(upper_local, fore_local, upper_world, fore_world, elbow, reached,
                   np.linalg.norm(reached - wrist, axis=-1))


__all__ = ["MIN_REST_BEND_DEG", "ArmPose", "RestArm", "elbow_positions", "pose_arm"]
