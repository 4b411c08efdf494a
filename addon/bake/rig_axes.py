"""The local axis each directly driven bone turns about (or slides along), measured from the rig's rest pose.

Jaw, finger, lid and brow bones come with any roll an exporter or importer gave them, so "local X" flexes one rig
and bends another's fingers backwards. Instead the axis is measured (``sdt_core.lifting.bone_axes``): the point a
joint carries (a finger's next joint head, the chin, the lid's edge) must move toward the palm, or down; a brow
slides up. A rig map's ``axes`` entry for a role still wins (docs/rigs.md §2). Axes are unit vectors in the keyed
bone's (control's) rest frame.
"""

from __future__ import annotations

import itertools
import logging
from typing import TYPE_CHECKING

import bpy
import numpy as np

from ..core_link.core_path import ensure_importable
from .rig_access import SIDES, bone_name, control_name

ensure_importable()

from rigs.roles import FINGER_JOINTS, FINGERS, axis_group  # noqa: E402
from sdt_core.errors import SdtError  # noqa: E402
from sdt_core.lifting.bone_axes import palm_normal, turn_axis  # noqa: E402

if TYPE_CHECKING:
    from rigs.rigmap import Detection

log = logging.getLogger(__name__)

_NEXT = dict(itertools.pairwise(FINGER_JOINTS))  # "01" -> "02", "02" -> "03"
_PREV = {b: a for a, b in _NEXT.items()}


def _head(obj: bpy.types.Object, name: str) -> np.ndarray:
    return np.array(obj.data.bones[name].head_local, np.float64)


def _mapped(obj: bpy.types.Object, rigmap: Detection, role: str) -> str | None:
    name = bone_name(rigmap, role)
    return name if name and name in obj.data.bones else None


def _farthest_point(obj: bpy.types.Object, name: str) -> np.ndarray:
    """The point a bone carries farthest from its head: its farthest descendant's head, or its tail (importers invent
    tails, so descendants come first)."""
    bone = obj.data.bones[name]
    head = _head(obj, name)
    points = [np.array(child.head_local, np.float64) for child in bone.children_recursive]
    points = [p for p in points if np.linalg.norm(p - head) > 1e-6 * max(bone.length, 1e-9)]
    if not points:
        return np.array(bone.tail_local, np.float64)
    return max(points, key=lambda p: float(np.linalg.norm(p - head)))


def _finger_point(obj: bpy.types.Object, rigmap: Detection, role: str) -> np.ndarray | None:
    """Offset of the point a finger joint carries: to the next joint's head, or the previous segment continued."""
    finger, joint, side = role.split(".")
    name = _mapped(obj, rigmap, role)
    if name is None:
        return None
    nxt = _NEXT.get(joint) and _mapped(obj, rigmap, f"{finger}.{_NEXT[joint]}.{side}")
    prv = _PREV.get(joint) and _mapped(obj, rigmap, f"{finger}.{_PREV[joint]}.{side}")
    if nxt:
        return _head(obj, nxt) - _head(obj, name)
    if prv:
        return _head(obj, name) - _head(obj, prv)
    return _farthest_point(obj, name) - _head(obj, name)


def _palm(obj: bpy.types.Object, rigmap: Detection, side: str) -> np.ndarray | None:
    hand, index = (_mapped(obj, rigmap, f"{role}.{side}") for role in ("hand", "index.01"))
    pinky = _mapped(obj, rigmap, f"pinky.01.{side}") or _mapped(obj, rigmap, f"ring.01.{side}")
    if hand is None or index is None or pinky is None:
        return None
    try:
        return palm_normal(_head(obj, hand), _head(obj, index), _head(obj, pinky), left=side == "L")
    except SdtError:
        return None


def _in_control_frame(obj: bpy.types.Object, rigmap: Detection, role: str, axis: np.ndarray) -> np.ndarray | None:
    control = control_name(rigmap, role)
    if not control or control not in obj.data.bones:
        return None
    rest = np.array(obj.data.bones[control].matrix_local, np.float64)[:3, :3]
    local = rest.T @ axis
    return local / np.linalg.norm(local)


def measured_axes(obj: bpy.types.Object, rigmap: Detection, frame: np.ndarray) -> dict[str, np.ndarray]:
    """Role -> ``(3,)`` unit axis in its control's rest frame, for the jaw, upper lids, brows and finger joints the
    rig has (roles whose geometry gives no axis are left out). ``frame`` is the character's ``C``."""
    down = frame.T @ np.array([0.0, 0.0, -1.0])
    out: dict[str, np.ndarray] = {}

    def put(role: str, axis_arm: np.ndarray) -> None:
        local = _in_control_frame(obj, rigmap, role, axis_arm)
        if local is not None:
            out[role] = local

    def turn(role: str, offset: np.ndarray | None, toward: np.ndarray) -> None:
        if offset is None:
            return
        try:
            put(role, turn_axis(offset, toward))
        except SdtError as exc:
            log.debug("no measured axis for %s: %s", role, exc)

    if name := _mapped(obj, rigmap, "jaw"):
        turn("jaw", _farthest_point(obj, name) - _head(obj, name), down)
    for side in SIDES:
        if name := _mapped(obj, rigmap, f"eyelid_upper.{side}"):
            turn(f"eyelid_upper.{side}", _farthest_point(obj, name) - _head(obj, name), down)
        if _mapped(obj, rigmap, f"brow.{side}"):
            put(f"brow.{side}", -down)
        palm = _palm(obj, rigmap, side)
        if palm is None:
            continue
        for finger in FINGERS:
            for joint in FINGER_JOINTS:
                role = f"{finger}.{joint}.{side}"
                if _mapped(obj, rigmap, role):
                    turn(role, _finger_point(obj, rigmap, role), palm)
    return out


def role_axis(rigmap: Detection, role: str, measured: dict[str, np.ndarray]) -> np.ndarray:
    """The ``(3,)`` local axis to drive a role about: the map's ``axes`` entry, else the measured axis, else the
    default (local X; Y for brows)."""
    explicit = rigmap.explicit_axis(role) if hasattr(rigmap, "explicit_axis") else None
    if explicit is None and role in measured:
        return measured[role]
    index, sign = explicit if explicit is not None else (rigmap.axis(role) if hasattr(rigmap, "axis") else (
        1 if axis_group(role) == "brow" else 0, 1.0))
    axis = np.zeros(3)
    axis[index] = sign
    return axis


__all__ = ["measured_axes", "role_axis"]
