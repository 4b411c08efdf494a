"""The shipped rig maps' ``axes``: a positive drive curls fingers toward the palm, opens the jaw, shuts the lids.

For every rig that tests can build or import (the default character, Rigify's metarig and generated rig, GENEA
Geneva, RobotExpressive), each driven role's control is turned by +20 degrees about the map's axis, and the mapped
bone's tail must move the right way: fingers and thumbs toward the palm (the palm normal from the wrist and the
index and pinky knuckles, by the hand's chirality), the jaw's and the lids' tails down (each direction taken
perpendicular to the bone, the only way its tail can move). Brows must rise when slid
along their axis. The best axis of the six is printed for each group, so a wrong entry names its fix.

The axes the bake measures from the rest pose where a map sets none (``addon.bake.rig_axes``) get the same check
on the 3ds-Max-Biped-style rig (no map; fingers rolled one way on the left and the other on the right) and on
GENEA Geneva and RobotExpressive with their maps' ``axes`` ignored.
"""

from __future__ import annotations

import math

import bpy
from helpers import RIGS, BlenderTestCase, enable_rigify, import_rig
from mathutils import Matrix, Quaternion, Vector

from addon.bake import bridge
from rigs import default_character
from rigs.roles import AXES, axis_group

CHARACTER = default_character.BLEND
ANGLE = math.radians(20.0)
DOWN = Vector((0.0, 0.0, -1.0))


def _palm_normal(obj, detection, side: str) -> Vector | None:
    """The palm's normal (armature space) from rest heads: -(index x pinky) on the left hand, + on the right."""
    bones = obj.data.bones
    names = [detection.mapped.get(role) for role in (f"hand.{side}", f"index.01.{side}", f"pinky.01.{side}")]
    if names[2] is None:
        names[2] = detection.mapped.get(f"ring.01.{side}")
    if None in names:
        return None
    wrist, index, pinky = (Vector(bones[n].head_local) for n in names)
    normal = (index - wrist).cross(pinky - wrist).normalized()
    return -normal if side == "L" else normal


def _down(obj) -> Vector:
    """The scene's down in the armature's own space (an FBX armature is Y up under a turned object)."""
    return (obj.matrix_world.to_3x3().inverted() @ DOWN).normalized()


def _tip(obj, detection, role: str, bone: str) -> Vector:
    """A point fixed to the bone, in its rest-local frame: the next joint's rest head, or (last joint) the joint
    continued by the previous segment; for a jaw or a lid its farthest descendant's head (GENEA's chin null).
    Importers guess bone tails, so the tail itself may point anywhere; it is the last resort."""
    bones = obj.data.bones
    if axis_group(role) in ("jaw", "eyelid"):
        head = Vector(bones[bone].head_local)
        below = [Vector(c.head_local) for c in bones[bone].children_recursive]
        below = [p for p in below if (p - head).length > 1e-6 * bones[bone].length]
        point = max(below, key=lambda p: (p - head).length) if below else Vector(bones[bone].tail_local)
        return bones[bone].matrix_local.inverted() @ point
    part, _, rest = role.partition(".")
    joint, _, side = rest.partition(".")
    nxt = {"01": "02", "02": "03"}.get(joint)
    prv = {"02": "01", "03": "02"}.get(joint)
    head = Vector(bones[bone].head_local)
    if nxt and detection.mapped.get(f"{part}.{nxt}.{side}", "") in bones:
        point = Vector(bones[detection.mapped[f"{part}.{nxt}.{side}"]].head_local)
    elif prv and detection.mapped.get(f"{part}.{prv}.{side}", "") in bones:
        point = 2 * head - Vector(bones[detection.mapped[f"{part}.{prv}.{side}"]].head_local)
    else:
        point = Vector(bones[bone].tail_local)
    return bones[bone].matrix_local.inverted() @ point


def _moved(obj, control: str, bone: str, tip: Vector, axis: str | Vector, slide: bool) -> tuple[Vector, Vector]:
    """``(motion, bone direction)``: how the tip (the bone's head, for a slide) moves when the control goes from
    its rest to +ANGLE about ``axis`` (or 1 cm along it), as the bake keys it; the control's pose is put back."""
    pbone = obj.pose.bones[control]
    saved = (pbone.rotation_mode, tuple(pbone.location), tuple(pbone.rotation_quaternion),
             tuple(pbone.rotation_euler))
    if isinstance(axis, str):
        vec = Vector((0.0, 0.0, 0.0))
        vec["XYZ".index(axis[-1])] = -1.0 if axis.startswith("-") else 1.0
    else:
        vec = Vector(axis)

    def point() -> Vector:
        posed = obj.pose.bones[bone]
        return Vector(posed.head) if slide else posed.matrix @ tip

    pbone.rotation_mode = "QUATERNION"
    pbone.location = (0.0, 0.0, 0.0)
    pbone.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    before = point()
    along = (before - Vector(obj.pose.bones[bone].head)).normalized()
    if slide:
        pbone.location = vec * 0.01
    else:
        pbone.rotation_quaternion = Quaternion(vec, ANGLE)
    bpy.context.view_layer.update()
    moved = point() - before
    pbone.rotation_mode, pbone.location, pbone.rotation_quaternion, pbone.rotation_euler = saved
    bpy.context.view_layer.update()
    return moved, along


def _scores(obj, detection) -> tuple[dict[str, dict[str, float]], dict[str, str]]:
    """Group (per side, or the role where the map names it) -> axis -> worst cosine between a bone's motion and
    where it should go, over its roles; and each such key -> one of its roles."""
    out: dict[str, dict[str, float]] = {}
    roles: dict[str, str] = {}
    for role, bone in detection.mapped.items():
        group = axis_group(role)
        control = detection.control(role)
        if group is None or control not in obj.pose.bones or role.startswith(("eyelid_lower", "eye.")):
            continue
        side = role[-1] if role[-2] == "." else ""
        want = _palm_normal(obj, detection, side) if group in ("finger", "thumb") else (
            -_down(obj) if group == "brow" else _down(obj))
        if want is None:
            continue
        key = f"{group}.{side}" if side else group
        axes = detection.rigmap.axes if detection.rigmap else {}
        key = role if role in axes else key
        roles.setdefault(key, role)
        tip = _tip(obj, detection, role, bone)
        for axis in AXES:
            moved, along = _moved(obj, control, bone, tip, axis, slide=group == "brow")
            toward = want if group == "brow" else (want - want.dot(along) * along).normalized()
            cos = moved.normalized().dot(toward) if moved.length > 1e-9 else -1.0
            out.setdefault(key, {})[axis] = min(out.get(key, {}).get(axis, 1.0), cos)
    return out, roles


def _want(obj, detection, role: str) -> Vector | None:
    group = axis_group(role)
    side = role[-1] if role[-2] == "." else ""
    if group in ("finger", "thumb"):
        return _palm_normal(obj, detection, side)
    return -_down(obj) if group == "brow" else _down(obj)


def _measured_scores(obj, detection) -> dict[str, float]:
    """Role -> cosine between a bone's motion about its measured axis and where it should go (all measured roles).

    The axes are measured on the rest pose, so every bone is put at rest first (RobotExpressive's glTF import poses
    its arms and fingers away from their rest); a parent's pose turns a joint and its palm alike."""
    from addon.bake import rig_axes, rig_geometry

    for pbone in obj.pose.bones:
        pbone.matrix_basis = Matrix.Identity(4)
    bpy.context.view_layer.update()
    frame = rig_geometry.frame_rotation(obj, detection)
    measured = rig_axes.measured_axes(obj, detection, frame)
    out = {}
    for role, axis in measured.items():
        bone, control = detection.mapped[role], detection.control(role)
        group = axis_group(role)
        want = _want(obj, detection, role)
        if want is None:
            continue
        moved, along = _moved(obj, control, bone, _tip(obj, detection, role, bone), Vector(axis), group == "brow")
        toward = want if group == "brow" else (want - want.dot(along) * along).normalized()
        out[role] = moved.normalized().dot(toward) if moved.length > 1e-9 else -1.0
    return out


class AxesTest(BlenderTestCase):
    def _check_measured(self, obj, label: str) -> None:
        detection = bridge.resolve_rigmap(obj)
        scores = _measured_scores(obj, detection)
        fingers = [r for r in scores if axis_group(r) in ("finger", "thumb")]
        print(f"\n    [{label}, measured] {len(scores)} roles ({len(fingers)} finger joints), worst "
              f"{min(scores.values()):+.2f} ({min(scores, key=scores.get)})", end="")
        assert len(fingers) == sum(axis_group(r) in ("finger", "thumb") for r in detection.mapped), scores
        wrong = {role: round(cos, 2) for role, cos in scores.items() if cos < 0.3}
        assert not wrong, f"{label}: measured axes move the wrong way: {wrong}"

    def test_measured_axes_on_the_biped_style_rig(self):
        """No map, no axes: every finger joint of the Biped-style rig curls toward its palm about the measured axis."""
        from procedural_rigs import build_biped

        bpy.ops.wm.read_factory_settings(use_empty=True)
        self._check_measured(build_biped(skin=False), "biped")

    def test_measured_axes_agree_with_the_fixture_maps(self):
        """GENEA Geneva and RobotExpressive with their maps' axes ignored: the measured axes flex them right."""
        self._check_measured(import_rig(RIGS / "genea_geneva" / "GenevaModel_v2_Tpose_Final.fbx")[0], "genea")
        bpy.ops.wm.read_factory_settings(use_empty=True)
        self._check_measured(import_rig(RIGS / "robot_expressive" / "RobotExpressive.glb")[0], "robot")

    def _check(self, obj, label: str) -> None:
        detection = bridge.resolve_rigmap(obj)
        scores, roles = _scores(obj, detection)
        assert scores, f"{label}: nothing to measure"
        wrong = []
        for key, by_axis in sorted(scores.items()):
            index, sign = detection.axis(roles[key])
            used = ("-" if sign < 0 else "") + "XYZ"[index]
            best = max(by_axis, key=by_axis.get)
            print(f"\n    [{label}] {key}: map {used} ({by_axis[used]:+.2f}), best {best} ({by_axis[best]:+.2f})",
                  end="")
            if by_axis[used] < 0.3:
                wrong.append(f"{key}: map axis {used} scores {by_axis[used]:+.2f}, {best} scores {by_axis[best]:+.2f}")
        assert not wrong, f"{label} ({detection.name}): " + "; ".join(wrong)

    def test_default_character(self):
        """The default character's fingers, thumbs, jaw and lids flex about +X; its brows rise along +Y."""
        bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
        self._check(bpy.data.objects["SDT_Character"], "default")

    def test_rigify_metarig_and_generated_rig(self):
        """Rigify's metarig and the rig generated from it (posed through its controls) flex the right way."""
        enable_rigify()
        bpy.ops.object.armature_human_metarig_add()
        metarig = bpy.context.active_object
        self._check(metarig, "rigify metarig")
        bpy.ops.pose.rigify_generate()
        rig = next(o for o in bpy.data.objects if o.type == "ARMATURE" and o is not metarig)
        rig.pose.bones["upper_arm_parent.L"]["IK_FK"] = 1.0
        rig.pose.bones["upper_arm_parent.R"]["IK_FK"] = 1.0
        self._check(rig, "rigify generated")

    def test_genea_geneva(self):
        """GENEA Geneva (FBX) flexes its fingers and jaw the right way with its map's axes."""
        self._check(import_rig(RIGS / "genea_geneva" / "GenevaModel_v2_Tpose_Final.fbx")[0], "genea")

    def test_robot_expressive(self):
        """RobotExpressive (glTF) curls its fingers toward the palm with its map's axes."""
        self._check(import_rig(RIGS / "robot_expressive" / "RobotExpressive.glb")[0], "robot")
