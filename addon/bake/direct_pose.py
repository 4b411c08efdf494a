"""Every keyed channel of a take, computed without evaluating the scene: trunk, neck, head, clavicles, arms, jaw,
fingers, eyelids and brows.

The angles come from the lifted take (already in armature space, ``sdt_core.lifting.rig_frame``);
``sdt_core.lifting.posing`` turns the trunk/head/shoulder tracks into local rotations of the rig's own chain and
``sdt_core.lifting.arm_pose`` solves each arm from its posed shoulder to its wrist target; the jaw, finger, lid and
brow channels turn about the measured (or the rig map's) axes (``rig_axes``). Quaternions are numpy ``(F, 4)``
arrays ``(w, x, y, z)``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import bpy
import numpy as np

from ..core_link.core_path import ensure_importable
from .rig_access import SIDES, BridgeError, bone_name, control_name
from .rig_axes import role_axis
from .rig_geometry import ArmChain

ensure_importable()

from rigs.roles import FINGER_JOINTS, FINGERS  # noqa: E402
from sdt_core.lifting import LiftedTake  # noqa: E402
from sdt_core.lifting.arm_pose import ArmPose, RestArm, pose_arm  # noqa: E402
from sdt_core.lifting.posing import (  # noqa: E402
    NECK_SHARE,
    ORDER,
    RestBone,
    UpperBodyPose,
    pose_upper_body,
    quat_conj,
    quat_mul,
    quat_rotate,
)
from sdt_core.lifting.rig_frame import carried  # noqa: E402

if TYPE_CHECKING:
    from rigs.rigmap import Detection

log = logging.getLogger(__name__)
__all__ = ["NECK_SHARE", "DirectPose", "amount", "arm_rest", "axis_rotations", "direct_pose", "rest_chain",
           "solve_arm"]

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def amount(rigmap: Detection, channel: str) -> float:
    """How far a fully driven channel moves this rig (rig map ``amounts``; defaults in ``rigs.roles.AMOUNTS``).

    The defaults suit the default character: a closure of 1 turns the upper lid 70° (its open lid edge sits 37°
    above the eye's front, a shut one about 35° below, about what a human upper lid travels); a brow raise of 1
    slides the brow 2.6 % of the shoulder width (9 mm); the jaw opens by the lifted angle (gain 1).
    """
    if hasattr(rigmap, "amount"):
        return rigmap.amount(channel)
    from rigs.roles import AMOUNTS

    return AMOUNTS[channel][0]


def axis_rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """``(F, 4)`` rotations by ``angles (F,)`` about the unit ``axis (3,)``."""
    half = 0.5 * np.asarray(angles, np.float64)
    return np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * np.asarray(axis, np.float64)], axis=1)


def _quat(matrix: Any) -> np.ndarray:  # a mathutils Matrix or Quaternion source
    return np.array(matrix.to_quaternion(), np.float64)


def _between(obj: bpy.types.Object, control: str, parent: str | None, head: np.ndarray,
             parent_head: np.ndarray | None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(turn, offset)`` that the posed bones between ``control`` and its chain parent's control add (posing's
    ``RestBone.between`` / ``offset``), or ``(None, None)`` when they are all at rest.

    Each such bone ``k`` turns its children by ``R_k · Q_k · R_k⁻¹`` (``Q_k`` its pose rotation, ``R_k`` its rest
    rotation) and moves them by its pose location ``t_k`` in its rest frame; folded down from the chain parent.
    """
    chain, bone = [], obj.pose.bones[control].parent
    while bone is not None and bone.name != parent:
        chain.append(bone)
        bone = bone.parent
    chain.reverse()
    if all(_at_rest(b) for b in chain):
        return None, None
    turn = IDENTITY
    offset = np.zeros(3)
    previous = parent_head if parent_head is not None else np.zeros(3)
    for b in chain:
        rest = _quat(b.bone.matrix_local)
        h = np.array(b.bone.head_local, float)
        t = np.array(b.matrix_basis.translation, float)
        offset = offset + quat_rotate(turn, h - previous) + quat_rotate(quat_mul(turn, rest), t)
        static = quat_mul(quat_mul(rest, _quat(b.matrix_basis)), quat_conj(rest))
        turn = quat_mul(turn, static)
        previous = h
    offset = offset + quat_rotate(turn, head - previous)
    return turn, offset


def _at_rest(pbone: bpy.types.PoseBone) -> bool:
    m = np.array(pbone.matrix_basis, float)
    return bool(np.abs(m - np.eye(4)).max() < 1e-7)


def rest_chain(obj: bpy.types.Object, rigmap: Detection,
               chains: dict[str, ArmChain] | None = None) -> dict[str, RestBone]:
    """The upper-body chain roles the rig has (posing.ORDER): rest heads, rest rotations and chain parents.

    Heads come from the mapped bones (the skeleton's geometry; an arm's shoulder joint from its chain); rotations
    and parents from the controls that get keyed (the same bones, except on generated Rigify), since a local
    rotation refers to the keyed bone's own rest frame and parent. A role's chain parent is the nearest control
    above it among these roles; bones in between are not driven and keep their pose (at rest, unless a previous
    action left one: then ``between`` / ``offset`` carry it).
    """
    bones = obj.data.bones
    present = {}
    for role in ORDER:
        name, control = bone_name(rigmap, role), control_name(rigmap, role)
        if chains and role.startswith("upper_arm."):
            name, control = chains[role[-1]].upper, chains[role[-1]].upper_control
        if name and name in bones and control and control in bones:
            present[role] = (name, control)
    by_control = {control: role for role, (_, control) in present.items()}
    rest = {}
    for role, (name, control) in present.items():
        parent = bones[control].parent
        while parent is not None and parent.name not in by_control:
            parent = parent.parent
        parent_role = by_control[parent.name] if parent is not None else None
        if parent_role is not None and ORDER.index(parent_role) >= ORDER.index(role):
            raise BridgeError(f"bone {control!r} ({role}) hangs below {parent.name!r} ({parent_role}); the "
                              f"upper-body chain must run {' -> '.join(ORDER[:4])} with the clavicles under the trunk")
        head = np.array(bones[name].head_local, float)
        parent_head = np.array(bones[present[parent_role][0]].head_local, float) if parent_role else None
        between, offset = _between(obj, control, parent.name if parent is not None else None, head, parent_head)
        rest[role] = RestBone(head, _quat(bones[control].matrix_local), parent_role, between, offset)
    return rest


def arm_rest(obj: bpy.types.Object, chain: ArmChain, forward: np.ndarray) -> RestArm:
    """The arm's rest pose for ``arm_pose``: joint heads from the chain, rotations of the keyed controls."""
    bones = obj.data.bones
    return RestArm(shoulder=np.array(bones[chain.upper].head_local, float),
                   elbow=np.array(bones[chain.elbow].head_local, float),
                   wrist=np.array(bones[chain.hand].head_local, float),
                   upper_rotation=_quat(bones[chain.upper_control].matrix_local),
                   fore_rotation=_quat(bones[chain.fore_control].matrix_local), forward=forward)


def solve_arm(rest: RestArm, lifted: LiftedTake, side: int, shoulder: np.ndarray,
              parent_turn: np.ndarray) -> ArmPose:
    """The arm's rotations for the take from where its shoulder is (``(F, 3)``) under its parent's turn."""
    return pose_arm(rest, shoulder, parent_turn, np.asarray(lifted.wrist, float)[:, side],
                    np.asarray(lifted.elbow_pole, float)[:, side])


@dataclass
class DirectPose:
    """What the bake keys without evaluating the scene.

    Attributes:
        rotations: pose-bone name -> ``(F, 4)`` local rotations.
        locations: pose-bone name -> ``(F, 3)`` local locations (the brows' slides).
        upper_body: the trunk/head/clavicle solution (world turns and posed heads by role), or None.
        arms: side -> the arm's solution, when the arms could be solved by forward kinematics.
        lifted: the take as posed: in armature space, carried along by the pose of the bones above the trunk.
    """

    rotations: dict[str, np.ndarray]
    locations: dict[str, np.ndarray]
    upper_body: UpperBodyPose | None
    arms: dict[str, ArmPose]
    lifted: LiftedTake | None = None


def _face_and_fingers(obj: bpy.types.Object, rigmap: Detection, lifted: LiftedTake,
                      axes: dict[str, np.ndarray]) -> DirectPose:
    rotations: dict[str, np.ndarray] = {}
    locations: dict[str, np.ndarray] = {}
    jaw = control_name(rigmap, "jaw")
    if jaw and jaw in obj.pose.bones:
        rotations[jaw] = axis_rotations(role_axis(rigmap, "jaw", axes),
                                        amount(rigmap, "jaw") * np.asarray(lifted.jaw, float))
    curls = np.asarray(lifted.finger_curl, float)
    for s, side in enumerate(SIDES):
        for f, finger in enumerate(FINGERS):
            for j, joint in enumerate(FINGER_JOINTS):
                role = f"{finger}.{joint}.{side}"
                name = control_name(rigmap, role)
                if name and name in obj.pose.bones:
                    rotations[name] = axis_rotations(role_axis(rigmap, role, axes), curls[:, s, f, j])
        if lifted.eyelids is not None:
            name = control_name(rigmap, f"eyelid_upper.{side}")
            if name and name in obj.pose.bones:
                angle = math.radians(amount(rigmap, "eyelid")) * np.asarray(lifted.eyelids, float)[:, s]
                rotations[name] = axis_rotations(role_axis(rigmap, f"eyelid_upper.{side}", axes), angle)
        if lifted.brows is not None:
            name = control_name(rigmap, f"brow.{side}")
            if name and name in obj.pose.bones:
                lift = amount(rigmap, "brow") * lifted.rig.shoulder_width
                axis = role_axis(rigmap, f"brow.{side}", axes)
                locations[name] = lift * np.asarray(lifted.brows, float)[:, s, None] * axis[None]
    return DirectPose(rotations, locations, None, {})


def direct_pose(obj: bpy.types.Object, rigmap: Detection, lifted: LiftedTake, chains: dict[str, ArmChain],
                axes: dict[str, np.ndarray], forward: np.ndarray, fk_arms: bool) -> DirectPose:
    """Every channel keyed directly; the arms too when ``fk_arms`` (their parents follow from the keys alone).

    The trunk leans by the lifted torso turn, the head ends at the lifted head turn (the neck carrying NECK_SHARE
    of it) whatever the trunk does, the clavicles swing so that the upper arms' heads follow the lifted shoulders
    (``sdt_core.lifting.posing``), and each arm reaches its wrist target from where its shoulder then is.
    """
    out = _face_and_fingers(obj, rigmap, lifted, axes)
    n = lifted.num_frames
    rest = rest_chain(obj, rigmap, chains)
    root = next((rest[role] for role in ORDER if role in rest and rest[role].parent is None), None)
    if root is not None and root.between is not None and root.offset is not None:
        lifted = carried(lifted, root.between, root.head, root.offset)  # the bones above the trunk hold a pose
    out.lifted = lifted
    if "head" in rest:
        body = pose_upper_body(rest, np.asarray(lifted.head_quaternion, float), lifted.torso_quaternion,
                               np.asarray(lifted.shoulder, float))
        for role, local in body.local.items():
            control = control_name(rigmap, role)
            if control is not None:  # always: rest_chain keeps only the roles that have a control
                out.rotations[control] = local
        out.upper_body = body
        log.debug("upper-arm heads off the lifted shoulders: max %.4f", float(body.shoulder_residual.max()))
    if not fk_arms:
        return out
    for s, side in enumerate(SIDES):
        role = f"upper_arm.{side}"
        pose = out.upper_body
        if pose is not None and role in pose.heads:
            shoulder = pose.heads[role]
        else:
            shoulder = np.tile(np.array(obj.data.bones[chains[side].upper].head_local, float), (n, 1))
        turns = pose.parent_turns if pose is not None else {}
        turn = turns[role] if role in turns else np.tile(IDENTITY, (n, 1))
        arm = solve_arm(arm_rest(obj, chains[side], forward), lifted, s, shoulder, turn)
        out.rotations[chains[side].upper_control] = arm.upper_local
        out.rotations[chains[side].fore_control] = arm.fore_local
        out.arms[side] = arm
    return out
