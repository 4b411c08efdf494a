"""The channels keyed directly (not through IK): trunk, neck, head, clavicles, jaw, fingers, eyelids and brows.

The angles come from the lifted take; ``sdt_core.lifting.posing`` turns the trunk/head/shoulder tracks into local
rotations of the rig's own chain; the jaw, finger, lid and brow channels turn about the rig map's ``axes``.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import bpy
import numpy as np
from mathutils import Quaternion

from ..core_link.core_path import ensure_importable
from .rig_access import SIDES, BridgeError, bone_name, control_name

ensure_importable()

from sdt_core.lifting import LiftedTake  # noqa: E402
from sdt_core.lifting.posing import NECK_SHARE, ORDER, RestBone, pose_upper_body  # noqa: E402

if TYPE_CHECKING:
    from rigs.rigmap import Detection

log = logging.getLogger(__name__)
__all__ = ["NECK_SHARE", "amount", "direct_locations", "direct_rotations", "rest_chain", "x_rotations"]

FINGERS = ("thumb", "index", "middle", "ring", "pinky")
JOINTS = ("01", "02", "03")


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


def x_rotations(angles: np.ndarray) -> list[Quaternion]:
    return [Quaternion((1.0, 0.0, 0.0), float(a)) for a in angles]

def _axis(rigmap: Detection, role: str) -> tuple[int, float]:
    """The map's local axis (index, sign) for a role (rig-map ``axes``; local X without a map that sets one)."""
    if hasattr(rigmap, "axis"):
        return rigmap.axis(role)
    return (1, 1.0) if role.startswith("brow") else (0, 1.0)

def _role_rotations(rigmap: Detection, role: str, angles: np.ndarray) -> list[Quaternion]:
    """Rotations by ``angles`` about the role's local axis from the rig map (default +X)."""
    index, sign = _axis(rigmap, role)
    axis = [0.0, 0.0, 0.0]
    axis[index] = sign
    return [Quaternion(axis, float(a)) for a in angles]

def _quats(values: np.ndarray) -> list[Quaternion]:
    return [Quaternion(tuple(q)) for q in np.asarray(values, float)]

def rest_chain(obj: bpy.types.Object, rigmap: Detection) -> dict[str, RestBone]:
    """The upper-body chain roles the rig has (posing.ORDER): rest heads, rest rotations and chain parents.

    Heads come from the mapped bones (the skeleton's geometry); rotations and parents from the controls that get
    keyed (the same bones, except on generated Rigify), since a local rotation refers to the keyed bone's own rest
    frame and parent. A role's chain parent is the nearest control above it among these roles; bones in between
    are not driven and stay at rest. The upper arms are included for their heads only (the IK poses them).
    """
    bones = obj.data.bones
    present = {}
    for role in ORDER:
        name, control = bone_name(rigmap, role), control_name(rigmap, role)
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
        rest[role] = RestBone(np.array(bones[name].head_local, float),
                              np.array(bones[control].matrix_local.to_quaternion(), float), parent_role)
    return rest

def direct_rotations(obj: bpy.types.Object, rigmap: Detection, lifted: LiftedTake) -> dict[str, list[Quaternion]]:
    """Pose-bone name -> per-frame local rotation: trunk, neck, head, clavicles, jaw and finger joints.

    The trunk leans by the lifted torso turn, the head ends at the lifted head turn (the neck carrying NECK_SHARE
    of it) whatever the trunk does, and the clavicles swing so that the upper arms' heads follow the lifted
    shoulders (``sdt_core.lifting.posing``). The arm IK then reaches the wrist targets from there.
    """
    out: dict[str, list[Quaternion]] = {}
    rest = rest_chain(obj, rigmap)
    if "head" in rest:
        pose = pose_upper_body(rest, np.asarray(lifted.head_quaternion, float), lifted.torso_quaternion,
                               np.asarray(lifted.shoulder, float))
        for role, local in pose.local.items():
            control = control_name(rigmap, role)
            if control is not None:  # always: rest_chain keeps only the roles that have a control
                out[control] = _quats(local)
        log.debug("upper-arm heads off the lifted shoulders: max %.4f", float(pose.shoulder_residual.max()))
    jaw = control_name(rigmap, "jaw")
    if jaw and jaw in obj.pose.bones:
        out[jaw] = _role_rotations(rigmap, "jaw", amount(rigmap, "jaw") * np.asarray(lifted.jaw, float))
    curls = np.asarray(lifted.finger_curl, float)
    for s, side in enumerate(SIDES):
        for f, finger in enumerate(FINGERS):
            for j, joint in enumerate(JOINTS):
                role = f"{finger}.{joint}.{side}"
                name = control_name(rigmap, role)
                if name and name in obj.pose.bones:
                    out[name] = _role_rotations(rigmap, role, curls[:, s, f, j])
    if lifted.eyelids is not None:
        for s, side in enumerate(SIDES):
            name = control_name(rigmap, f"eyelid_upper.{side}")
            if name and name in obj.pose.bones:
                out[name] = _role_rotations(rigmap, f"eyelid_upper.{side}",
                                            math.radians(amount(rigmap, "eyelid"))
                                            * np.asarray(lifted.eyelids, float)[:, s])
    return out

def direct_locations(obj: bpy.types.Object, rigmap: Detection, lifted: LiftedTake) -> dict[str, np.ndarray]:
    """Pose-bone name -> ``(F, 3)`` local location: the brows slide along their local axis (Y) as they raise."""
    out: dict[str, np.ndarray] = {}
    if lifted.brows is None:
        return out
    lift = amount(rigmap, "brow") * lifted.rig.shoulder_width
    for s, side in enumerate(SIDES):
        name = control_name(rigmap, f"brow.{side}")
        if name and name in obj.pose.bones:
            index, sign = _axis(rigmap, f"brow.{side}")
            loc = np.zeros((lifted.num_frames, 3))
            loc[:, index] = sign * lift * np.asarray(lifted.brows, float)[:, s]
            out[name] = loc
    return out
