"""A rig's geometry as the bake needs it: the character's frame, each arm's real chain, and what FK can predict.

* **Frame**: lifting works with Z up, facing −Y (``sdt_core.lifting.rig_frame``); an armature's own space may point
  anywhere (an FBX import is Y up under a rotated object). The frame comes from the rest pose: up from the lowest
  trunk bone to the neck, left from the right shoulder joint to the left one.
* **Arm chains**: the roles name bones, but the joints are geometric. The shoulder joint is the head of the
  highest bone on the hand's ancestor path at the upper-arm role's head (GENEA's zero-length ``b_l_arm`` above its
  ``b_l_arm_twist``), the elbow likewise at the forearm's head; the bones in between (twist and helper bones) are
  riders, not driven. A role mapped to a bone off the path (a twist bone hanging beside the arm) is moved to the
  path bone at the same joint.
* **FK or evaluation**: where no bone above the arm carries a constraint and every one inherits its parent's
  rotation, the pose follows from the keyed rotations alone (forward kinematics, no scene evaluation); otherwise
  (a generated Rigify rig, whose controls hang from constraint-driven mechanism bones) the bake reads the upper
  arm's parent from the evaluated rig, frame by frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import bpy
import numpy as np

from ..core_link.core_path import ensure_importable
from .rig_access import SIDES, BridgeError, bone_name, control_name, require

ensure_importable()

from sdt_core.errors import SdtError  # noqa: E402
from sdt_core.lifting import RigMeasurements  # noqa: E402
from sdt_core.lifting.rig_frame import character_rotation  # noqa: E402

if TYPE_CHECKING:
    from rigs.rigmap import Detection

JOINT_TOLERANCE = 0.02  # bones whose heads lie within this share of the upper arm's length share a joint
FORWARD = np.array([0.0, -1.0, 0.0])  # the character's forward in rig space


@dataclass(frozen=True)
class ArmChain:
    """One arm as a chain of joints (bone names).

    Attributes:
        side: ``"R"`` or ``"L"``.
        upper, elbow, hand: the bones whose heads are the shoulder joint, the elbow and the wrist.
        upper_control, fore_control: the bones keyed for the upper arm and the forearm (the joint bones, or the
            rig map's controls on a constraint-driven rig).
        riders: bones on the path between them (twist, helpers): not driven, they follow.
    """

    side: str
    upper: str
    elbow: str
    hand: str
    upper_control: str
    fore_control: str
    riders: tuple[str, ...] = ()


def _head(obj: bpy.types.Object, name: str) -> np.ndarray:
    return np.array(obj.data.bones[name].head_local, np.float64)


def _path(obj: bpy.types.Object, hand: str) -> list[str]:
    """The hand's ancestors, nearest first."""
    out, bone = [], obj.data.bones[hand].parent
    while bone is not None:
        out.append(bone.name)
        bone = bone.parent
    return out


def _joint_on_path(obj: bpy.types.Object, path: list[str], mapped: str, tolerance: float,
                   stop: set[str]) -> str | None:
    """The highest path bone at the joint of ``mapped`` (its head): ``mapped`` itself if on the path, else the
    path bone nearest its head, then up while the parent's head is within ``tolerance`` (not into ``stop``)."""
    target = _head(obj, mapped)
    if mapped in path:
        i = path.index(mapped)
    else:
        dist = [np.linalg.norm(_head(obj, name) - target) for name in path]
        if not dist or min(dist) > tolerance:
            return None
        i = int(np.argmin(dist))
    while (i + 1 < len(path) and path[i + 1] not in stop
           and np.linalg.norm(_head(obj, path[i + 1]) - target) <= tolerance):
        i += 1
    return path[i]


def _has_controls(rigmap: Detection) -> bool:
    """Whether the map poses controls instead of the skinned bones (a Detection wraps its map; a RigMap is one)."""
    source = getattr(rigmap, "rigmap", rigmap)
    return bool(getattr(source, "controls", None))


def arm_chain(obj: bpy.types.Object, rigmap: Detection, side: str) -> ArmChain:
    """The arm's real chain on one side (module docstring); BridgeError when the hand does not hang from it."""
    bones = require(obj, rigmap, [f"upper_arm.{side}", f"forearm.{side}", f"hand.{side}"])
    hand = bones[f"hand.{side}"]
    path = _path(obj, hand)
    tolerance = JOINT_TOLERANCE * float(np.linalg.norm(_head(obj, bones[f"forearm.{side}"])
                                                       - _head(obj, bones[f"upper_arm.{side}"])))
    others = {b for role, b in rigmap.mapped.items() if not role.startswith(("upper_arm.", "forearm.", "hand."))}
    upper = _joint_on_path(obj, path, bones[f"upper_arm.{side}"], tolerance, others)
    if upper is None:
        raise BridgeError(f"armature {obj.name!r}: the hand {hand!r} does not hang from the upper arm "
                          f"{bones[f'upper_arm.{side}']!r} (no bone above the hand sits at its shoulder joint)")
    below = path[:path.index(upper)]
    elbow = _joint_on_path(obj, below, bones[f"forearm.{side}"], tolerance, others | {upper})
    if elbow is None:
        raise BridgeError(f"armature {obj.name!r}: no bone between the upper arm {upper!r} and the hand {hand!r} "
                          f"sits at the elbow (the forearm {bones[f'forearm.{side}']!r})")
    riders = tuple(name for name in below if name != elbow)
    controls: list[str] = []
    for role, joint in ((f"upper_arm.{side}", upper), (f"forearm.{side}", elbow)):
        name = control_name(rigmap, role) if _has_controls(rigmap) else joint
        if name is None or name not in obj.pose.bones:
            raise BridgeError(f"armature {obj.name!r} lacks the control bone {name!r} of the {side} arm")
        controls.append(name)
    return ArmChain(side, upper, elbow, hand, controls[0], controls[1], riders)


def _neck_points(obj: bpy.types.Object, rigmap: Detection) -> tuple[np.ndarray, np.ndarray]:
    """(neck base, head joint) in armature space: the neck bone's head and the head bone's head, or the head bone's
    head and tail when the rig has no neck."""
    head = require(obj, rigmap, ["head"])["head"]
    neck = bone_name(rigmap, "neck")
    if neck and neck in obj.data.bones:
        return _head(obj, neck), _head(obj, head)
    return _head(obj, head), np.array(obj.data.bones[head].tail_local, np.float64)


def frame_rotation(obj: bpy.types.Object, rigmap: Detection, chains: dict[str, ArmChain] | None = None) -> np.ndarray:
    """``(3, 3)`` ``C`` with ``p_rig = C · p_armature`` (``sdt_core.lifting.rig_frame``), from the rest pose."""
    chains = chains or {side: arm_chain(obj, rigmap, side) for side in SIDES}
    neck, _ = _neck_points(obj, rigmap)
    names = [bone_name(rigmap, role) for role in ("hips", "spine", "chest")]
    trunk = [name for name in names if name and name in obj.data.bones]
    if not trunk:
        raise BridgeError(f"armature {obj.name!r} lacks the trunk bones (spine or chest) to tell up from down")
    low = max((_head(obj, name) for name in trunk), key=lambda p: float(np.linalg.norm(p - neck)))
    left = _head(obj, chains["L"].upper) - _head(obj, chains["R"].upper)
    try:
        return character_rotation(neck - low, left)
    except SdtError as exc:
        raise BridgeError(f"armature {obj.name!r}: {exc}") from exc


def measure_rig(obj: bpy.types.Object, rigmap: Detection) -> RigMeasurements:
    """The rig's rest-pose measurements in rig space (``C`` applied): joints from the arm chains, neck and head."""
    chains = {side: arm_chain(obj, rigmap, side) for side in SIDES}
    c = frame_rotation(obj, rigmap, chains)
    neck, top = _neck_points(obj, rigmap)
    joints = {}
    for side, name in (("R", "right"), ("L", "left")):
        chain = chains[side]
        joints[f"shoulder_{name}"] = c @ _head(obj, chain.upper)
        joints[f"elbow_{name}"] = c @ _head(obj, chain.elbow)
        joints[f"wrist_{name}"] = c @ _head(obj, chain.hand)
        knuckle = bone_name(rigmap, f"middle.01.{side}")
        tip = (_head(obj, knuckle) if knuckle and knuckle in obj.data.bones
               else np.array(obj.data.bones[chain.hand].tail_local, np.float64))
        joints[f"hand_tip_{name}"] = c @ tip
    try:
        return RigMeasurements.from_joints(neck=c @ neck, head=c @ top, name=obj.name, **joints)
    except SdtError as exc:
        raise BridgeError(f"cannot measure the rig {obj.name!r}: {exc}") from exc


def _simple(pbone: bpy.types.PoseBone) -> bool:
    """Whether a bone's pose follows from its parent and its own keys alone (no live constraint, inherited turn)."""
    live = any(not c.mute and c.influence > 0.0 for c in pbone.constraints)
    return not live and pbone.bone.use_inherit_rotation


def needs_evaluation(obj: bpy.types.Object, chains: dict[str, ArmChain]) -> bool:
    """Whether the upper arms' parents must be read from the evaluated rig (a bone above them is not simple)."""
    for chain in chains.values():
        parent = obj.pose.bones[chain.upper_control].parent
        while parent is not None:
            if not _simple(parent):
                return True
            parent = parent.parent
    return False


def chain_warnings(obj: bpy.types.Object, chains: dict[str, ArmChain]) -> list[str]:
    """Constraints on the arm chains themselves, which may override the keyed rotations (the reach check tells)."""
    out = []
    for chain in chains.values():
        keyed = chain.upper_control != chain.upper  # a map's controls: only they are keyed
        names = [chain.upper_control, chain.fore_control] if keyed else [chain.upper, *chain.riders, chain.hand]
        for name in dict.fromkeys(names):
            if not _simple(obj.pose.bones[name]):
                out.append(f"{name!r} ({chain.side} arm) has constraints or does not inherit its parent's rotation")
    return out


def metres_per_unit(obj: bpy.types.Object) -> float:
    """The armature object's world scale (rig units -> scene units, metres in a metric scene)."""
    return float(np.cbrt(abs(np.linalg.det(np.array(obj.matrix_world)[:3, :3]))))


__all__ = ["FORWARD", "JOINT_TOLERANCE", "ArmChain", "arm_chain", "chain_warnings", "frame_rotation",
           "measure_rig", "metres_per_unit", "needs_evaluation"]
