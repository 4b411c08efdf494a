"""Measure a rig's rest pose and bake a lifted take onto it: the entry of ``bake/``, where numpy meets bpy.

``measure_rig`` reads rest-pose bone heads (armature space) into ``RigMeasurements``. ``apply_lifted`` drives the
arms with temporary IK (empties for the wrist targets and elbow poles, keyed in bulk), keys the trunk lean, neck,
head, clavicles, jaw, eyelids, brows and finger curls directly (``direct_pose``), sets a generated Rigify rig's
IK/FK switches to FK, bakes everything with visual keying into one new action (``keying``) and removes every
helper; on any error it removes what it made and restores the previous action, mode, selection, switches and frame.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import bpy
import numpy as np
from mathutils import Matrix, Vector

from .. import blender_compat
from ..core_link.core_path import ensure_importable
from .direct_pose import direct_locations, direct_rotations, x_rotations
from .keying import bake_visual, key_curves, rotation_tracks
from .rig_access import SIDES, BridgeError, bone_name, control_name, require

ensure_importable()

from sdt_core.lifting import LiftedTake, RigMeasurements  # noqa: E402

if TYPE_CHECKING:
    from rigs.rigmap import Detection

log = logging.getLogger(__name__)

HELPER_PREFIX = "SDT_tmp_"
PRE_BEND = math.radians(10.0)  # initial elbow flex (local X) the IK solve starts from
# Generated Rigify arms blend IK and FK by this pose-bone property (1 = FK, checked in Blender 3.4 and 5.0); the
# bake poses the FK controls, so the new action keys it to 1 and the static value is put back afterwards.
IK_FK_SWITCH = ("upper_arm_parent.{side}", "IK_FK", 1.0)
__all__ = ["HELPER_PREFIX", "BridgeError", "apply_lifted", "measure_rig", "resolve_rigmap", "unique_action_name"]


def measure_rig(armature_obj: bpy.types.Object, rigmap: Detection) -> RigMeasurements:
    """The rig's rest-pose measurements (armature space, from bone heads; ``rigmap`` is a rigmap Detection)."""
    roles = [f"{part}.{side}" for side in SIDES for part in ("upper_arm", "forearm", "hand")] + ["head"]
    bones = require(armature_obj, rigmap, roles)
    data = armature_obj.data.bones

    def head(role: str) -> tuple[float, float, float]:
        return tuple(data[bones[role] if role in bones else bone_name(rigmap, role)].head_local)

    neck_name = bone_name(rigmap, "neck")
    if neck_name and neck_name in data:
        neck, top = tuple(data[neck_name].head_local), head("head")
    else:  # no neck bone: the head bone spans neck -> head
        neck, top = head("head"), tuple(data[bones["head"]].tail_local)
    tips = {}
    for side in SIDES:
        knuckle = bone_name(rigmap, f"middle.01.{side}")
        tips[side] = (tuple(data[knuckle].head_local) if knuckle and knuckle in data
                      else tuple(data[bones[f"hand.{side}"]].tail_local))
    return RigMeasurements.from_joints(
        shoulder_right=head("upper_arm.R"), elbow_right=head("forearm.R"), wrist_right=head("hand.R"),
        shoulder_left=head("upper_arm.L"), elbow_left=head("forearm.L"), wrist_left=head("hand.L"),
        neck=neck, head=top, hand_tip_right=tips["R"], hand_tip_left=tips["L"], name=armature_obj.name)

def unique_action_name(name: str) -> str:
    """``name``, or ``name.001``, ``name.002``... : never the name of an existing action."""
    if name not in bpy.data.actions:
        return name
    for i in range(1, 10000):
        candidate = f"{name}.{i:03d}"
        if candidate not in bpy.data.actions:
            return candidate
    raise BridgeError(f"too many actions named {name!r}")

@dataclass
class _State:
    """What apply_lifted changes and must put back (or clean up) on failure."""

    mode: str
    active: bpy.types.Object | None
    selected: list
    frame: int
    action: bpy.types.Action | None
    bone_selection: dict[str, bool]
    frame_range: tuple[int, int]
    empties: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    constraints: list = field(default_factory=list)  # (pose bone name, constraint name)
    props: dict = field(default_factory=dict)  # (pose bone name, property) -> value before the bake

def _new_empty(state: _State, name: str, parent: bpy.types.Object,
               collection: bpy.types.Collection) -> bpy.types.Object:
    empty = bpy.data.objects.new(HELPER_PREFIX + name, None)
    empty.empty_display_size = 0.05
    state.empties.append(empty)
    collection.objects.link(empty)
    empty.parent = parent  # armature-space positions become the empty's local location
    empty.matrix_parent_inverse = Matrix.Identity(4)
    return empty

def _key_empty(state: _State, empty: bpy.types.Object, frames: np.ndarray, positions: np.ndarray) -> None:
    action = blender_compat.new_action(HELPER_PREFIX + empty.name, empty)
    state.actions.append(action)
    key_curves(action, "location", frames, positions, "Object Transforms")
    blender_compat.assign_action(empty, action)

def _signed_angle(u: Vector, v: Vector, axis: Vector) -> float:
    a = u.angle(v, 0.0)
    return -a if u.cross(v).dot(axis) < 0 else a

def _calibrate_pole(obj: bpy.types.Object, constraint: bpy.types.Constraint, forearm: str, lifted: LiftedTake,
                    side: int, start_frame: int) -> float:
    """Find the pole angle that puts the elbow where the lifted take has it (it depends on the bones' rolls)."""
    s, e, w = (np.asarray(getattr(lifted, k), float)[:, side] for k in ("shoulder", "elbow", "wrist"))
    axis = w - s
    axis_n = axis / np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
    off = (e - s) - np.sum((e - s) * axis_n, axis=1, keepdims=True) * axis_n
    frame = int(np.argmax(np.linalg.norm(off, axis=1)))  # the most bent elbow: the best-defined plane
    scene = bpy.context.scene
    scene.frame_set(start_frame + frame)

    def elbow_error(angle: float) -> tuple[float, Vector]:
        constraint.pole_angle = angle
        bpy.context.view_layer.update()
        got = Vector(obj.pose.bones[forearm].head)
        return (got - Vector(e[frame])).length, got

    _, got = elbow_error(0.0)
    ax = Vector(axis_n[frame])
    want_off = Vector(off[frame])
    got_off = (got - Vector(s[frame]))
    got_off -= got_off.dot(ax) * ax
    if got_off.length < 1e-9 or want_off.length < 1e-9:
        return 0.0
    delta = _signed_angle(got_off, want_off, ax)
    best = min(((elbow_error(c)[0], c) for c in (delta, -delta, 0.0)), key=lambda t: t[0])
    constraint.pole_angle = best[1]
    log.debug("pole angle of %s: %.1f deg (elbow error %.4f)", forearm, math.degrees(best[1]), best[0])
    return best[1]

def _switches(obj: bpy.types.Object) -> list[tuple[str, str, float]]:
    """The rig's IK/FK switches that must be FK for the bake to drive it: (pose bone, property, value)."""
    bone, prop, value = IK_FK_SWITCH
    out = []
    for side in SIDES:
        pbone = obj.pose.bones.get(bone.format(side=side))
        if pbone is not None and prop in pbone:
            out.append((pbone.name, prop, value))
    return out

def _capture(obj: bpy.types.Object) -> _State:
    scene = bpy.context.scene
    view_layer = bpy.context.view_layer
    return _State(mode=obj.mode if obj.mode else "OBJECT", active=view_layer.objects.active,
                  selected=[o for o in view_layer.objects if o.select_get()], frame=scene.frame_current,
                  action=obj.animation_data.action if obj.animation_data else None,
                  bone_selection={b.name: blender_compat.bone_selected(obj, b.name) for b in obj.pose.bones},
                  frame_range=(scene.frame_start, scene.frame_end))

def _restore(obj: bpy.types.Object, state: _State, action: bpy.types.Action | None) -> None:
    """Back to the captured mode, selection and frame, with ``action`` (the new one, or the old on failure)."""
    view_layer = bpy.context.view_layer
    if obj.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for (bone, prop), value in state.props.items():
        obj.pose.bones[bone][prop] = value
    for name, selected in state.bone_selection.items():
        if name in obj.pose.bones:
            blender_compat.select_bone(obj, name, selected)
    for o in view_layer.objects:
        o.select_set(o in state.selected)
    view_layer.objects.active = state.active
    current = obj.animation_data.action if obj.animation_data else None
    if current is not action:
        if obj.animation_data is not None and action is None:
            obj.animation_data.action = None
        elif action is not None:
            blender_compat.assign_action(obj, action)
    if state.mode != "OBJECT" and state.active is obj:
        bpy.ops.object.mode_set(mode=state.mode)
    bpy.context.scene.frame_set(state.frame)

def _cleanup(obj: bpy.types.Object, state: _State) -> None:
    for bone, con_name in state.constraints:
        pbone = obj.pose.bones.get(bone)
        con = pbone.constraints.get(con_name) if pbone else None
        if con is not None:
            pbone.constraints.remove(con)
    state.constraints.clear()
    for empty in state.empties:
        bpy.data.objects.remove(empty, do_unlink=True)
    state.empties.clear()
    for action in state.actions:
        if action.name in bpy.data.actions:
            blender_compat.remove_action(action)
    state.actions.clear()

def apply_lifted(armature_obj: bpy.types.Object, rigmap: Detection, lifted: LiftedTake, *, start_frame: int,
                 action_name: str) -> bpy.types.Action:
    """Bake ``lifted`` (already at the scene's fps) onto the armature as a new action starting at ``start_frame``.

    The new action is named ``action_name`` (or ``action_name.001``... if taken) and assigned; the previous action
    gets a fake user. On failure nothing created survives and the previous state is restored.
    """
    obj = armature_obj
    if obj is None or obj.type != "ARMATURE":
        raise BridgeError("apply_lifted needs an armature object")
    arm_roles = {f"{p}.{side}": None for side in SIDES for p in ("upper_arm", "forearm", "hand")}
    require(obj, rigmap, arm_roles)
    controls: dict[str, str] = {}  # arm role -> the pose bone that gets keyed
    for role in arm_roles:
        name = control_name(rigmap, role)
        if name is None or name not in obj.pose.bones:
            raise BridgeError(f"armature {obj.name!r} lacks the control bone {name!r} for {role}")
        controls[role] = name
    n = lifted.num_frames
    if n < 1:
        raise BridgeError("the lifted take has no frames")
    frames = np.arange(start_frame, start_frame + n, dtype=np.float64)
    state = _capture(obj)
    view_layer = bpy.context.view_layer
    collection = bpy.context.scene.collection
    try:
        if obj.mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        if state.action is not None:
            state.action.use_fake_user = True  # never lose the user's animation
        driven: list[str] = []
        switches = _switches(obj)
        for bone, prop, value in switches:
            state.props[(bone, prop)] = obj.pose.bones[bone][prop]
            obj.pose.bones[bone][prop] = value
        for s, side in enumerate(SIDES):
            forearm = controls[f"forearm.{side}"]
            target = _new_empty(state, f"wrist.{side}", obj, collection)
            pole = _new_empty(state, f"pole.{side}", obj, collection)
            _key_empty(state, target, frames, np.asarray(lifted.wrist, float)[:, s])
            _key_empty(state, pole, frames, np.asarray(lifted.elbow_pole, float)[:, s])
            con = obj.pose.bones[forearm].constraints.new("IK")
            con.name = HELPER_PREFIX + "ik"
            state.constraints.append((forearm, con.name))
            con.target = target
            con.pole_target = pole
            con.chain_count = 2
            con.use_tail = True
            driven += [controls[f"upper_arm.{side}"], forearm]
        # head, jaw, fingers: keyed directly into a temporary action that the bake reads through visual keying
        rotations = direct_rotations(obj, rigmap, lifted)
        for side in SIDES:  # the solver needs a bent start: with a straight rest elbow the pole stalls it
            rotations[controls[f"forearm.{side}"]] = x_rotations(np.full(n, PRE_BEND))
        temp = blender_compat.new_action(HELPER_PREFIX + "direct", obj)
        state.actions.append(temp)
        for name, quats in rotations.items():
            path, values = rotation_tracks(obj.pose.bones[name], quats)
            key_curves(temp, path, frames, values, name)
            driven.append(name)
        for name, loc in direct_locations(obj, rigmap, lifted).items():
            key_curves(temp, f'pose.bones["{name}"].location', frames, loc, name)
            driven.append(name)
        blender_compat.assign_action(obj, temp)
        view_layer.objects.active = obj
        for o in view_layer.objects:
            o.select_set(o is obj)
        for s, side in enumerate(SIDES):
            forearm = controls[f"forearm.{side}"]
            con = obj.pose.bones[forearm].constraints[HELPER_PREFIX + "ik"]
            _calibrate_pole(obj, con, forearm, lifted, s, start_frame)
        baked = bake_visual(obj, driven, start_frame, start_frame + n - 1)
        if baked is None or baked is temp or baked is state.action:
            raise BridgeError("the bake did not make a new action")
        state.actions.append(baked)  # removed on failure until it is handed over below
        for bone, prop, value in switches:
            key_curves(baked, f'pose.bones["{bone}"]["{prop}"]', frames, np.full((n, 1), value), bone)
        baked.name = unique_action_name(action_name)
        _cleanup_constraints_and_empties(obj, state)
        state.actions.remove(baked)
        _cleanup(obj, state)
        _restore(obj, state, baked)
        return baked
    except BaseException:
        log.exception("applying the lifted take failed; restoring the rig")
        try:
            _cleanup(obj, state)
        finally:
            _restore(obj, state, state.action)
        raise

def _cleanup_constraints_and_empties(obj: bpy.types.Object, state: _State) -> None:
    actions = state.actions
    state.actions = []
    _cleanup(obj, state)
    state.actions = actions

def resolve_rigmap(armature_obj: bpy.types.Object, mode: str = "AUTO", builtin: str = "",
                   path: str = "") -> Detection:
    """The rig map of an armature as a ``rigs.rigmap.Detection``: detected, a built-in one by name, or a file.

    A map whose roles contradict the armature's hierarchy (a forearm above its upper arm) raises RigMapError.
    """
    from rigs.rigmap import builtin_maps, check_order, detect_map, load_map, match_map

    names = [b.name for b in armature_obj.data.bones]
    if mode == "BUILTIN":
        maps = builtin_maps()
        if builtin not in maps:
            raise BridgeError(f"no built-in rig map {builtin!r}; built-in maps: {', '.join(sorted(maps))}")
        detection = match_map(maps[builtin], names)
    elif mode == "FILE":
        detection = match_map(load_map(bpy.path.abspath(path)), names)
    else:
        detection = detect_map(names)
    parents = {b.name: b.parent.name if b.parent else None for b in armature_obj.data.bones}
    check_order(detection.mapped, parents, detection.rigmap.source if detection.rigmap else detection.name)
    return detection
