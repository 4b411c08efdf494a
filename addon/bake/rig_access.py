"""How the bridge reads a rig map: the bone and the control of a role, required bones, and the bridge's error."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import bpy

from ..errors import AddonError

if TYPE_CHECKING:
    from rigs.rigmap import Detection

SIDES = ("R", "L")  # LiftedTake side index 0 = right, 1 = left


class BridgeError(AddonError):
    """The rig cannot take the lifted tracks (a missing bone, a bad frame range); meant for the user."""

def bone_name(rigmap: Detection, role: str) -> str | None:
    return rigmap.mapped.get(role)

def control_name(rigmap: Detection, role: str) -> str | None:
    """The bone to pose for a role: the map's control (generated Rigify) or the mapped bone."""
    return rigmap.control(role) if hasattr(rigmap, "control") else rigmap.mapped.get(role)

def require(obj: bpy.types.Object, rigmap: Detection, roles: Iterable[str]) -> dict[str, str]:
    bones = {}
    missing = []
    for role in roles:
        name = bone_name(rigmap, role)
        if name is None or name not in obj.data.bones:
            missing.append(f"{role} ({name})" if name else role)
        else:
            bones[role] = name
    if missing:
        raise BridgeError(f"armature {obj.name!r} lacks the bone(s) for: {', '.join(missing)}")
    return bones

def armature_of(obj: bpy.types.Object | None) -> bpy.types.Object | None:
    """The armature an object stands for: itself, the armature its Armature modifier deforms it with (a selected
    character mesh), or the armature it is parented to; None when there is none."""
    if obj is None or obj.type == "ARMATURE":
        return obj
    for modifier in getattr(obj, "modifiers", ()):
        if modifier.type == "ARMATURE" and modifier.object is not None and modifier.object.type == "ARMATURE":
            return modifier.object
    parent = obj.parent
    while parent is not None:
        if parent.type == "ARMATURE":
            return parent
        parent = parent.parent
    return None
