"""The character's own frame: from a rig's armature space (any up axis, any facing) to lifting's rig space and back.

Lifting works in one space: **Z up, the character faces −Y, its left is +X** (:mod:`.rig`). An armature's own space
need not be that: an FBX import keeps its Y-up bones under a rotated object (the GENEA character), a glTF rig may
point its armature's −Y up (CesiumMan). The rig's geometry says where it faces: up runs from the trunk to the neck,
left from the right shoulder joint to the left one. :func:`character_rotation` turns those two directions into
the rotation ``C`` with ``p_rig = C · p_armature``; the Blender side measures the rest pose through it, and
:func:`to_armature` turns a :class:`~.take.LiftedTake` lifted in rig space back into armature space, where bones
are keyed (positions ``Cᵀ · p``, turns ``Cᵀ · W · C``). The frame is a pure rotation: rig space keeps the
armature's origin and units.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..errors import KeypointError
from .rotations import matrix_to_quaternion
from .take import LiftedTake

POSITIONS = ("shoulder", "elbow", "wrist", "elbow_pole")
TURNS = ("head_quaternion", "torso_quaternion")


def character_rotation(up: np.ndarray, left: np.ndarray) -> np.ndarray:
    """``(3, 3)`` rotation ``C`` taking armature-space vectors into rig space (rows: rig X, Y, Z in armature space).

    Args:
        up: ``(3,)`` the character's up in armature space (e.g. neck minus hips); kept exactly.
        left: ``(3,)`` the character's left (left shoulder minus right shoulder); made perpendicular to ``up``.
    """
    up = np.asarray(up, np.float64)
    left = np.asarray(left, np.float64)
    if not (np.all(np.isfinite(up)) and np.all(np.isfinite(left))):
        raise KeypointError(f"rig frame: non-finite up {up.tolist()} or left {left.tolist()}")
    nu = np.linalg.norm(up)
    if nu < 1e-12:
        raise KeypointError("rig frame: the trunk has no length (the neck sits on the hips), so 'up' is unknown")
    z = up / nu
    x = left - np.dot(left, z) * z
    nx = np.linalg.norm(x)
    if nx < 1e-6 * max(float(np.linalg.norm(left)), 1e-12) or nx < 1e-12:
        raise KeypointError("rig frame: the shoulders lie on the trunk's axis, so 'left' is unknown")
    x /= nx
    y = np.cross(z, x)  # Z × X = Y: with +X left and +Z up, +Y is behind the character (it faces −Y)
    return np.stack([x, y, z])


def _turns_to_armature(q: np.ndarray, c: np.ndarray) -> np.ndarray:
    """World turns ``(..., 4)`` in rig space -> armature space: ``Cᵀ · W · C`` as quaternions."""
    from .posing import quat_conj, quat_mul

    qc = matrix_to_quaternion(c)
    return quat_mul(quat_mul(quat_conj(qc), q), qc)


def to_armature(lifted: LiftedTake, rotation: np.ndarray) -> LiftedTake:
    """The same take in armature space: positions ``Cᵀ · p``, head and torso turns ``Cᵀ · W · C``.

    Angles (``head_rotation``, ``torso_rotation``), the jaw, curls, lids and brows are the character's own and
    do not change; ``info["rig_frame"]`` records ``C``. The identity returns the take unchanged.
    """
    c = np.asarray(rotation, np.float64)
    if c.shape != (3, 3) or not np.allclose(c @ c.T, np.eye(3), atol=1e-6):
        raise KeypointError(f"rig frame: expected a (3, 3) rotation, got {np.round(c, 4).tolist()}")
    if np.allclose(c, np.eye(3), atol=1e-12):
        return lifted
    # (Cᵀ p)ᵀ = pᵀ C
    changes: dict[str, Any] = {name: np.asarray(getattr(lifted, name), np.float64) @ c for name in POSITIONS}
    for name in TURNS:
        value = getattr(lifted, name)
        if value is not None:
            changes[name] = _turns_to_armature(np.asarray(value, np.float64), c)
    info = dict(lifted.info, rig_frame=c.tolist())
    return dataclasses.replace(lifted, info=info, **changes)


def carried(lifted: LiftedTake, turn: np.ndarray, pivot: np.ndarray, to: np.ndarray) -> LiftedTake:
    """The take carried along by a rigid motion of the whole character (armature space): positions
    ``p -> turn · (p − pivot) + to``, world turns ``W -> turn · W``.

    An imported rig's root often holds a pose of its own (RobotExpressive's root stands the skeleton up from its
    bind pose): the take, measured on the rest pose, must go where that pose carries the character.
    """
    from .posing import quat_mul, quat_rotate

    turn = np.asarray(turn, np.float64)
    pivot, to = np.asarray(pivot, np.float64), np.asarray(to, np.float64)
    changes = {name: quat_rotate(turn, np.asarray(getattr(lifted, name), np.float64) - pivot) + to
               for name in POSITIONS}
    for name in TURNS:
        value = getattr(lifted, name)
        if value is not None:
            changes[name] = quat_mul(np.broadcast_to(turn, np.shape(value)), np.asarray(value, np.float64))
    return dataclasses.replace(lifted, **changes)


__all__ = ["carried", "character_rotation", "to_armature"]
