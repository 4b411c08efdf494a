"""Posing the upper-body chain from lifted tracks: world turns per role, forward kinematics, local rotations.

The add-on keys local rotations; the lifting speaks in *world turns*: rotations in armature space relative to the
rest pose (``W``, so a bone's posed orientation is ``W · R_rest``). For a bone ``b`` whose nearest driven ancestor is
``a`` (bones between them stay at rest), the local rotation is

    L_b = R_rest_b⁻¹ · (W_a⁻¹ · W_b) · R_rest_b

and its head lands at ``p_b = p_a + W_a (h_b − h_a)`` (rest heads ``h``; no pose translation anywhere). Turns:

* spine and chest: the lifted torso turn ``T`` (:mod:`.torso`), the spine taking :data:`SPINE_SHARE` and the chest
  the rest, so the chest ends at ``T`` (both share one axis, so they compose exactly);
* neck and head: the head turn ``q`` is absolute (measured against the camera, like ``T``), so the head ends at
  ``q`` and the neck at :data:`NECK_SHARE` of it, whatever the chest does underneath;
* clavicles (``shoulder.L/R``): the smallest swing, at most :data:`CLAVICLE_LIMIT_DEG`, that points the clavicle
  from its posed head at the lifted shoulder, so the upper arm's head follows the take's shoulder motion.

Quaternions are ``(w, x, y, z)`` like :mod:`.rotations`. Pure numpy: the add-on passes rest heads and rotations in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

import numpy as np

from .rotations import slerp

SPINE_SHARE: Final = 0.4  # share of the torso turn in the lower spine bone (the chest carries the whole)
NECK_SHARE: Final = 0.35  # share of a head turn carried by the neck (a common animation split)
CLAVICLE_LIMIT_DEG: Final = 20.0  # largest clavicle swing from rest (elevation/protraction range ~ ±30°)
ORDER: Final = ("spine", "chest", "neck", "head", "shoulder.R", "shoulder.L", "upper_arm.R", "upper_arm.L")
IDENTITY: Final = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class RestBone:
    """A role's rest bone: its head (armature space), its rest rotation ``(w, x, y, z)``, its chain parent role.

    Bones between a role and its chain parent (or above a root role) are not driven; where they hold a pose of
    their own (an imported rig's previous action leaves one), ``between`` is the turn they add and ``offset`` the
    parent-to-head vector, both in the chain parent's turned frame: the bone's parent turns by ``W_a · between``
    and its head lands at ``p_a + W_a · offset`` (for a root: turn ``between``, head ``offset``). None: those
    bones are at rest (no turn, the rest offset ``h_b − h_a``).
    """

    head: np.ndarray
    rotation: np.ndarray
    parent: str | None = None
    between: np.ndarray | None = None
    offset: np.ndarray | None = None


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a · b`` of ``(..., 4)`` quaternions."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, np.float64) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate ``(..., 3)`` vectors by unit ``(..., 4)`` quaternions."""
    v = np.asarray(v, np.float64)
    qv = np.concatenate([np.zeros((*v.shape[:-1], 1)), v], axis=-1)
    return quat_mul(quat_mul(q, qv), quat_conj(q))[..., 1:]


def swing(u: np.ndarray, v: np.ndarray, max_angle: float) -> np.ndarray:
    """``(F, 4)`` shortest-arc rotations taking directions ``u`` toward ``v`` (``(F, 3)``), at most ``max_angle``."""
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    axis = np.cross(u, v)
    sin = np.linalg.norm(axis, axis=-1)
    angle = np.minimum(np.arctan2(sin, np.sum(u * v, axis=-1)), max_angle)
    axis = axis / np.maximum(sin, 1e-12)[:, None]
    q = np.concatenate([np.cos(angle / 2)[:, None], np.sin(angle / 2)[:, None] * axis], axis=-1)
    return np.where((sin > 1e-12)[:, None], q, IDENTITY)


def _share(q: np.ndarray, share: float) -> np.ndarray:
    return slerp(np.broadcast_to(IDENTITY, q.shape), q, np.full(len(q), share))


@dataclass(frozen=True)
class UpperBodyPose:
    """Per-frame results of :func:`pose_upper_body`.

    Attributes:
        local: role -> ``(F, 4)`` local rotations to key (only the roles driven here).
        world: role -> ``(F, 4)`` world turns (every role of the chain, driven or inherited).
        heads: role -> ``(F, 3)`` posed head positions.
        shoulder_residual: ``(F, 2)`` distance from the upper arm's posed head to the lifted shoulder (R, L).
        parent_turns: role -> ``(F, 4)`` world turn of the role bone's actual parent (its chain parent's turn and
            what the bones between add).
    """

    local: dict[str, np.ndarray]
    world: dict[str, np.ndarray]
    heads: dict[str, np.ndarray]
    shoulder_residual: np.ndarray
    parent_turns: dict[str, np.ndarray] = field(default_factory=dict)


def pose_upper_body(rest: dict[str, RestBone], head_q: np.ndarray, torso_q: np.ndarray | None,
                    shoulders: np.ndarray | None) -> UpperBodyPose:
    """World turns, posed heads and local rotations of the chain roles in ``rest`` (a subset of :data:`ORDER`).

    Args:
        rest: role -> :class:`RestBone`; ``parent`` names the nearest role above it in ``rest`` (None: a root that
            stays at rest). ``upper_arm.R/L`` are read for their heads only (the IK poses them).
        head_q: ``(F, 4)`` lifted head turn. ``torso_q``: ``(F, 4)`` torso turn, or None (trunk at rest).
        shoulders: ``(F, 2, 3)`` lifted shoulder positions, or None (clavicles at rest).
    """
    n = len(head_q)
    torso = None if torso_q is None else np.asarray(torso_q, np.float64)
    world: dict[str, np.ndarray] = {}
    parents: dict[str, np.ndarray] = {}  # role -> world turn of its bone's actual parent
    heads: dict[str, np.ndarray] = {}
    driven: list[str] = []
    for role in ORDER:
        if role not in rest:
            continue
        bone = rest[role]
        parent = bone.parent
        a_world = world[parent] if parent else np.tile(IDENTITY, (n, 1))
        offset = bone.offset if bone.offset is not None else bone.head - (rest[parent].head if parent else 0.0)
        heads[role] = heads[parent] + quat_rotate(a_world, offset) if parent else np.tile(offset, (n, 1))
        p_world = a_world if bone.between is None else quat_mul(a_world, np.broadcast_to(bone.between, (n, 4)))
        parents[role] = p_world
        turn = None
        if role in ("spine", "chest") and torso is not None:
            turn = _share(torso, SPINE_SHARE) if role == "spine" and "chest" in rest else torso
        elif role == "head":
            turn = np.asarray(head_q, np.float64)
        elif role == "neck" and "head" in rest:
            turn = _share(np.asarray(head_q, np.float64), NECK_SHARE)
        elif role.startswith("shoulder.") and shoulders is not None and f"upper_arm.{role[-1]}" in rest:
            side = 0 if role.endswith("R") else 1
            arm = rest[f"upper_arm.{role[-1]}"]
            v_rest = arm.offset if arm.offset is not None and arm.parent == role else arm.head - bone.head
            aim = swing(quat_rotate(p_world, v_rest), shoulders[:, side] - heads[role],
                        np.deg2rad(CLAVICLE_LIMIT_DEG))
            turn = quat_mul(aim, p_world)
        world[role] = p_world if turn is None else turn
        if turn is not None:
            driven.append(role)
    local = {}
    for role in driven:
        rel = quat_mul(quat_conj(parents[role]), world[role])
        r = rest[role].rotation
        local[role] = quat_mul(quat_mul(quat_conj(r), rel), r)
    residual = np.zeros((n, 2))
    if shoulders is not None:
        for side, tag in enumerate("RL"):
            if f"upper_arm.{tag}" in heads:
                residual[:, side] = np.linalg.norm(heads[f"upper_arm.{tag}"] - shoulders[:, side], axis=-1)
    return UpperBodyPose(local, world, heads, residual, parents)


__all__ = ["CLAVICLE_LIMIT_DEG", "NECK_SHARE", "ORDER", "SPINE_SHARE", "RestBone", "UpperBodyPose",
           "pose_upper_body", "quat_conj", "quat_mul", "quat_rotate", "swing"]
