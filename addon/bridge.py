"""The only place numpy arrays meet bpy: measure a rig's rest pose, and bake a lifted take onto it.

``measure_rig`` reads rest-pose bone heads (armature space) into ``RigMeasurements``. ``apply_lifted`` drives the
arms with temporary IK (empties for the wrist targets and elbow poles, keyed in bulk), keys the trunk lean, neck,
head, clavicles (``sdt_core.lifting.posing``), jaw, eyelids, brows and finger curls directly (about the rig map's
``axes``), sets a generated Rigify rig's IK/FK switches to FK, bakes everything with visual keying into one new action
and removes every helper; on any error it removes what it made and restores the previous action, mode, selection,
switches and frame.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils import Matrix, Quaternion, Vector

from . import compat
from .core_path import ensure_importable

ensure_importable()

from sdt_core.lifting import LiftedTake, RigMeasurements  # noqa: E402
from sdt_core.lifting.posing import NECK_SHARE as NECK_SHARE  # noqa: E402
from sdt_core.lifting.posing import ORDER, RestBone, pose_upper_body  # noqa: E402

log = logging.getLogger(__name__)

SIDES = ("R", "L")  # LiftedTake side index 0 = right, 1 = left
FINGERS = ("thumb", "index", "middle", "ring", "pinky")
JOINTS = ("01", "02", "03")
HELPER_PREFIX = "SDT_tmp_"
PRE_BEND = math.radians(10.0)  # initial elbow flex (local X) the IK solve starts from
# A closure of 1 turns the upper lid this far about its local X. The default character's open lid edge sits 37°
# above the eye's front and a shut one about 35° below it (docs/rigs.md), about what a human upper lid travels.
EYELID_CLOSE = math.radians(70.0)
# Generated Rigify arms blend IK and FK by this pose-bone property (1 = FK, checked in Blender 3.4 and 5.0); the
# bake poses the FK controls, so the new action keys it to 1 and the static value is put back afterwards.
IK_FK_SWITCH = ("upper_arm_parent.{side}", "IK_FK", 1.0)
BROW_LIFT = 0.026  # of the shoulder width, along the brow's local Y at a raise of 1: 9 mm on the default character


class BridgeError(Exception):
    """The rig cannot take the lifted tracks (a missing bone, a bad frame range); meant for the user."""


def _bone(rigmap, role: str) -> str | None:
    return rigmap.mapped.get(role)


def _control(rigmap, role: str) -> str | None:
    """The bone to pose for a role: the map's control (generated Rigify) or the mapped bone."""
    return rigmap.control(role) if hasattr(rigmap, "control") else rigmap.mapped.get(role)


def _require(obj: bpy.types.Object, rigmap, roles: Iterable[str]) -> dict[str, str]:
    bones = {}
    missing = []
    for role in roles:
        name = _bone(rigmap, role)
        if name is None or name not in obj.data.bones:
            missing.append(f"{role} ({name})" if name else role)
        else:
            bones[role] = name
    if missing:
        raise BridgeError(f"armature {obj.name!r} lacks the bone(s) for: {', '.join(missing)}")
    return bones


def measure_rig(armature_obj: bpy.types.Object, rigmap) -> RigMeasurements:
    """The rig's rest-pose measurements (armature space, from bone heads; ``rigmap`` is a rigmap Detection)."""
    roles = [f"{part}.{side}" for side in SIDES for part in ("upper_arm", "forearm", "hand")] + ["head"]
    bones = _require(armature_obj, rigmap, roles)
    data = armature_obj.data.bones

    def head(role: str) -> tuple[float, float, float]:
        return tuple(data[bones[role] if role in bones else _bone(rigmap, role)].head_local)

    neck_name = _bone(rigmap, "neck")
    if neck_name and neck_name in data:
        neck, top = tuple(data[neck_name].head_local), head("head")
    else:  # no neck bone: the head bone spans neck -> head
        neck, top = head("head"), tuple(data[bones["head"]].tail_local)
    tips = {}
    for side in SIDES:
        knuckle = _bone(rigmap, f"middle.01.{side}")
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


def _key_curves(action: bpy.types.Action, data_path: str, frames: np.ndarray, values: np.ndarray,
                group: str) -> None:
    """One F-curve per column of ``values`` (F, K), keyed in bulk, linear between frames."""
    for index in range(values.shape[1]):
        curve = compat.new_fcurve(action, data_path, index, group)
        curve.keyframe_points.add(len(frames))
        co = np.empty((len(frames), 2), dtype=np.float64)
        co[:, 0] = frames
        co[:, 1] = values[:, index]
        curve.keyframe_points.foreach_set("co", co.ravel())
        curve.keyframe_points.foreach_set("interpolation", [1] * len(frames))  # LINEAR
        curve.update()


def _rotation_tracks(pbone: bpy.types.PoseBone, quats: list[Quaternion]) -> tuple[str, np.ndarray]:
    """Local rotations as the F-curve data path and values of the bone's rotation mode."""
    path = f'pose.bones["{pbone.name}"]'
    mode = pbone.rotation_mode
    if mode == "QUATERNION":
        out, prev = [], None
        for q in quats:
            q = q.copy()
            if prev is not None and prev.dot(q) < 0:
                q.negate()
            out.append(tuple(q))
            prev = q
        return f"{path}.rotation_quaternion", np.asarray(out)
    if mode == "AXIS_ANGLE":
        out = []
        for q in quats:
            axis, angle = q.to_axis_angle()
            out.append((angle, *axis))
        return f"{path}.rotation_axis_angle", np.asarray(out)
    out, prev = [], None
    for q in quats:
        e = q.to_euler(mode, prev) if prev is not None else q.to_euler(mode)
        out.append(tuple(e))
        prev = e
    return f"{path}.rotation_euler", np.asarray(out)


def _x_rotations(angles: np.ndarray) -> list[Quaternion]:
    return [Quaternion((1.0, 0.0, 0.0), float(a)) for a in angles]


def _axis(rigmap, role: str) -> tuple[int, float]:
    """The map's local axis (index, sign) for a role (rig-map ``axes``; local X without a map that sets one)."""
    if hasattr(rigmap, "axis"):
        return rigmap.axis(role)
    return (1, 1.0) if role.startswith("brow") else (0, 1.0)


def _role_rotations(rigmap, role: str, angles: np.ndarray) -> list[Quaternion]:
    """Rotations by ``angles`` about the role's local axis from the rig map (default +X)."""
    index, sign = _axis(rigmap, role)
    axis = [0.0, 0.0, 0.0]
    axis[index] = sign
    return [Quaternion(axis, float(a)) for a in angles]


def _quats(values: np.ndarray) -> list[Quaternion]:
    return [Quaternion(tuple(q)) for q in np.asarray(values, float)]


def _rest_chain(obj: bpy.types.Object, rigmap) -> dict[str, RestBone]:
    """The upper-body chain roles the rig has (posing.ORDER): rest heads, rest rotations and chain parents.

    Heads come from the mapped bones (the skeleton's geometry); rotations and parents from the controls that get
    keyed (the same bones, except on generated Rigify), since a local rotation refers to the keyed bone's own rest
    frame and parent. A role's chain parent is the nearest control above it among these roles; bones in between
    are not driven and stay at rest. The upper arms are included for their heads only (the IK poses them).
    """
    bones = obj.data.bones
    present = {}
    for role in ORDER:
        name, control = _bone(rigmap, role), _control(rigmap, role)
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


def _direct_rotations(obj: bpy.types.Object, rigmap, lifted: LiftedTake) -> dict[str, list[Quaternion]]:
    """Pose-bone name -> per-frame local rotation: trunk, neck, head, clavicles, jaw and finger joints.

    The trunk leans by the lifted torso turn, the head ends at the lifted head turn (the neck carrying NECK_SHARE
    of it) whatever the trunk does, and the clavicles swing so that the upper arms' heads follow the lifted
    shoulders (``sdt_core.lifting.posing``). The arm IK then reaches the wrist targets from there.
    """
    out: dict[str, list[Quaternion]] = {}
    rest = _rest_chain(obj, rigmap)
    if "head" in rest:
        pose = pose_upper_body(rest, np.asarray(lifted.head_quaternion, float), lifted.torso_quaternion,
                               np.asarray(lifted.shoulder, float))
        for role, local in pose.local.items():
            out[_control(rigmap, role)] = _quats(local)
        log.debug("upper-arm heads off the lifted shoulders: max %.4f", float(pose.shoulder_residual.max()))
    jaw = _control(rigmap, "jaw")
    if jaw and jaw in obj.pose.bones:
        out[jaw] = _role_rotations(rigmap, "jaw", np.asarray(lifted.jaw, float))
    curls = np.asarray(lifted.finger_curl, float)
    for s, side in enumerate(SIDES):
        for f, finger in enumerate(FINGERS):
            for j, joint in enumerate(JOINTS):
                role = f"{finger}.{joint}.{side}"
                name = _control(rigmap, role)
                if name and name in obj.pose.bones:
                    out[name] = _role_rotations(rigmap, role, curls[:, s, f, j])
    if lifted.eyelids is not None:
        for s, side in enumerate(SIDES):
            name = _control(rigmap, f"eyelid_upper.{side}")
            if name and name in obj.pose.bones:
                out[name] = _role_rotations(rigmap, f"eyelid_upper.{side}",
                                            EYELID_CLOSE * np.asarray(lifted.eyelids, float)[:, s])
    return out


def _direct_locations(obj: bpy.types.Object, rigmap, lifted: LiftedTake) -> dict[str, np.ndarray]:
    """Pose-bone name -> ``(F, 3)`` local location: the brows slide along their local axis (Y) as they raise."""
    out: dict[str, np.ndarray] = {}
    if lifted.brows is None:
        return out
    lift = BROW_LIFT * lifted.rig.shoulder_width
    for s, side in enumerate(SIDES):
        name = _control(rigmap, f"brow.{side}")
        if name and name in obj.pose.bones:
            index, sign = _axis(rigmap, f"brow.{side}")
            loc = np.zeros((lifted.num_frames, 3))
            loc[:, index] = sign * lift * np.asarray(lifted.brows, float)[:, s]
            out[name] = loc
    return out


def _new_empty(state: _State, name: str, parent: bpy.types.Object, collection) -> bpy.types.Object:
    empty = bpy.data.objects.new(HELPER_PREFIX + name, None)
    empty.empty_display_size = 0.05
    state.empties.append(empty)
    collection.objects.link(empty)
    empty.parent = parent  # armature-space positions become the empty's local location
    empty.matrix_parent_inverse = Matrix.Identity(4)
    return empty


def _key_empty(state: _State, empty: bpy.types.Object, frames: np.ndarray, positions: np.ndarray) -> None:
    action = compat.new_action(HELPER_PREFIX + empty.name, empty)
    state.actions.append(action)
    _key_curves(action, "location", frames, positions, "Object Transforms")
    compat.assign_action(empty, action)


def _signed_angle(u: Vector, v: Vector, axis: Vector) -> float:
    a = u.angle(v, 0.0)
    return -a if u.cross(v).dot(axis) < 0 else a


def _calibrate_pole(obj, constraint, forearm: str, lifted: LiftedTake, side: int, start_frame: int) -> float:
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


def _bake(obj: bpy.types.Object, bones: list[str], frame_start: int, frame_end: int) -> bpy.types.Action:
    """Visual keying of ``bones`` over the frames into a new action, written in bulk.

    For each frame the scene is evaluated (constraints and all) and each bone's visual transform is read in its
    local space, exactly as ``nla.bake(visual_keying=True)`` does; but the keys are written once per F-curve with
    ``foreach_set``. Blender 3.4's bake inserts them one by one, which grows with the curve: 28.5 s for 60 s of
    speech on the default character, against about 1 s this way.
    """
    scene = bpy.context.scene
    pbones = [obj.pose.bones[name] for name in dict.fromkeys(bones)]  # each bone once, in order
    frames = np.arange(frame_start, frame_end + 1, dtype=np.float64)
    loc = np.empty((len(pbones), len(frames), 3))
    scale = np.empty_like(loc)
    rots: list[list[Quaternion]] = [[] for _ in pbones]
    for i, frame in enumerate(range(frame_start, frame_end + 1)):
        scene.frame_set(frame)
        for j, pbone in enumerate(pbones):
            local = obj.convert_space(pose_bone=pbone, matrix=pbone.matrix, from_space="POSE", to_space="LOCAL")
            t, q, s = local.decompose()
            loc[j, i], scale[j, i] = t, s
            rots[j].append(q)
    action = compat.new_action("baked", obj)
    for j, pbone in enumerate(pbones):
        path = f'pose.bones["{pbone.name}"]'
        _key_curves(action, f"{path}.location", frames, loc[j], pbone.name)
        rot_path, values = _rotation_tracks(pbone, rots[j])
        _key_curves(action, rot_path, frames, values, pbone.name)
        _key_curves(action, f"{path}.scale", frames, scale[j], pbone.name)
    compat.assign_action(obj, action)
    return action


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
                  bone_selection={b.name: compat.bone_selected(obj, b.name) for b in obj.pose.bones},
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
            compat.select_bone(obj, name, selected)
    for o in view_layer.objects:
        o.select_set(o in state.selected)
    view_layer.objects.active = state.active
    current = obj.animation_data.action if obj.animation_data else None
    if current is not action:
        if obj.animation_data is not None and action is None:
            obj.animation_data.action = None
        elif action is not None:
            compat.assign_action(obj, action)
    if state.mode != "OBJECT" and state.active is obj:
        bpy.ops.object.mode_set(mode=state.mode)
    bpy.context.scene.frame_set(state.frame)


def _cleanup(obj: bpy.types.Object, state: _State) -> None:
    for bone_name, con_name in state.constraints:
        pbone = obj.pose.bones.get(bone_name)
        con = pbone.constraints.get(con_name) if pbone else None
        if con is not None:
            pbone.constraints.remove(con)
    state.constraints.clear()
    for empty in state.empties:
        bpy.data.objects.remove(empty, do_unlink=True)
    state.empties.clear()
    for action in state.actions:
        if action.name in bpy.data.actions:
            compat.remove_action(action)
    state.actions.clear()


def apply_lifted(armature_obj: bpy.types.Object, rigmap, lifted: LiftedTake, *, start_frame: int,
                 action_name: str) -> bpy.types.Action:
    """Bake ``lifted`` (already at the scene's fps) onto the armature as a new action starting at ``start_frame``.

    The new action is named ``action_name`` (or ``action_name.001``... if taken) and assigned; the previous action
    gets a fake user. On failure nothing created survives and the previous state is restored.
    """
    obj = armature_obj
    if obj is None or obj.type != "ARMATURE":
        raise BridgeError("apply_lifted needs an armature object")
    arm_roles = {f"{p}.{side}": None for side in SIDES for p in ("upper_arm", "forearm", "hand")}
    _require(obj, rigmap, arm_roles)
    for role in arm_roles:
        name = _control(rigmap, role)
        if name is None or name not in obj.pose.bones:
            raise BridgeError(f"armature {obj.name!r} lacks the control bone {name!r} for {role}")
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
            forearm = _control(rigmap, f"forearm.{side}")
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
            driven += [_control(rigmap, f"upper_arm.{side}"), forearm]
        # head, jaw, fingers: keyed directly into a temporary action that the bake reads through visual keying
        rotations = _direct_rotations(obj, rigmap, lifted)
        for side in SIDES:  # the solver needs a bent start: with a straight rest elbow the pole stalls it
            rotations[_control(rigmap, f"forearm.{side}")] = _x_rotations(np.full(n, PRE_BEND))
        temp = compat.new_action(HELPER_PREFIX + "direct", obj)
        state.actions.append(temp)
        for name, quats in rotations.items():
            path, values = _rotation_tracks(obj.pose.bones[name], quats)
            _key_curves(temp, path, frames, values, name)
            driven.append(name)
        for name, loc in _direct_locations(obj, rigmap, lifted).items():
            _key_curves(temp, f'pose.bones["{name}"].location', frames, loc, name)
            driven.append(name)
        compat.assign_action(obj, temp)
        view_layer.objects.active = obj
        for o in view_layer.objects:
            o.select_set(o is obj)
        for s, side in enumerate(SIDES):
            forearm = _control(rigmap, f"forearm.{side}")
            con = obj.pose.bones[forearm].constraints[HELPER_PREFIX + "ik"]
            _calibrate_pole(obj, con, forearm, lifted, s, start_frame)
        baked = _bake(obj, driven, start_frame, start_frame + n - 1)
        if baked is None or baked is temp or baked is state.action:
            raise BridgeError("the bake did not make a new action")
        state.actions.append(baked)  # removed on failure until it is handed over below
        for bone, prop, value in switches:
            _key_curves(baked, f'pose.bones["{bone}"]["{prop}"]', frames, np.full((n, 1), value), bone)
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


def resolve_rigmap(armature_obj: bpy.types.Object, mode: str = "AUTO", builtin: str = "", path: str = ""):
    """The rig map of an armature as a ``rigs.rigmap.Detection``: detected, a built-in one by name, or a file."""
    from rigs.rigmap import builtin_maps, detect_map, load_map, match_map

    names = [b.name for b in armature_obj.data.bones]
    if mode == "BUILTIN":
        maps = builtin_maps()
        if builtin not in maps:
            raise BridgeError(f"no built-in rig map {builtin!r}; built-in maps: {', '.join(sorted(maps))}")
        return match_map(maps[builtin], names)
    if mode == "FILE":
        return match_map(load_map(bpy.path.abspath(path)), names)
    return detect_map(names)
