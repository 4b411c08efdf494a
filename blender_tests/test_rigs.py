"""Rigs inside Blender: the default character, the fixture rigs through Blender's importers, Rigify, the .blend."""

from __future__ import annotations

import math

import bpy
from helpers import REPO, RIGS, BlenderTestCase, enable_rigify, import_rig, reset
from mathutils import Vector

from rigs.default_character import BLEND, BODY_NAME, NAME
from rigs.default_character.build import COMMAND, build
from rigs.default_character.skeleton import COLLECTIONS, arm_frame, mirror
from rigs.rigmap import RigMapError, builtin_maps, check_order, detect_map
from rigs.roles import REQUIRED_ROLES


def _axis(bone: bpy.types.Bone, column: int) -> tuple[float, float, float]:
    return tuple(bone.matrix_local.col[column][:3])


def _dot(a, b) -> float:
    return sum(x * y for x, y in zip(a, b, strict=True))


def _weights(obj: bpy.types.Object) -> list[dict[str, float]]:
    names = {group.index: group.name for group in obj.vertex_groups}
    return [{names[g.group]: g.weight for g in v.groups if g.weight > 0} for v in obj.data.vertices]


def _evaluated_coords(obj: bpy.types.Object) -> list[tuple[float, float, float]]:
    bpy.context.view_layer.update()
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    coords = [tuple(obj.matrix_world @ v.co) for v in mesh.vertices]
    evaluated.to_mesh_clear()
    return coords


def _parents(obj: bpy.types.Object) -> dict[str, str | None]:
    return {b.name: b.parent.name if b.parent else None for b in obj.data.bones}


def _report(label: str, detection) -> None:
    missing = ", ".join(detection.missing) or "none"
    print(f"\n[detect] {label}: map={detection.name} score={detection.score} fit={detection.fit} "
          f"mapped={len(detection.mapped)}/{len(detection.mapped) + len(detection.missing)} missing: {missing}")


class DefaultCharacterTest(BlenderTestCase):
    def setUp(self) -> None:
        super().setUp()
        self.arm = build()
        self.body = bpy.data.objects[BODY_NAME]

    def test_has_every_role_of_the_default_map(self):
        """A fresh build in an empty scene has a bone for every role of default.json, and detection picks it."""
        assert self.arm.name == NAME
        bones = self.arm.data.bones
        for role, bone in builtin_maps()["default"].bones.items():
            assert bone in bones, role
        detection = detect_map([b.name for b in bones])
        assert (detection.name, detection.fit, detection.by_pattern) == ("default", 1.0, frozenset()), detection

    def test_a_map_with_arm_and_forearm_swapped_is_refused(self):
        """The add-on's map resolution refuses a map file that swaps upper arm and forearm, naming both bones."""
        import json
        import shutil
        import tempfile
        from pathlib import Path

        from addon.bake import bridge

        data = json.loads((REPO / "rigs" / "maps" / "default.json").read_text())
        data["bones"]["upper_arm.L"], data["bones"]["forearm.L"] = "forearm.L", "upper_arm.L"
        folder = Path(tempfile.mkdtemp(prefix="sdt_swapped_"))
        self.addCleanup(shutil.rmtree, folder, True)
        (folder / "swapped.json").write_text(json.dumps(data))
        with self.assertRaisesRegex(RigMapError, r"upper_arm.L \('forearm.L'\) hangs below forearm.L"):
            bridge.resolve_rigmap(self.arm, "FILE", path=str(folder / "swapped.json"))
        assert bridge.resolve_rigmap(self.arm).name == "default"

    def test_mesh_is_fully_skinned(self):
        """Every vertex is weighted to deforming bones (weights summing to 1) and the modifier drives the armature."""
        modifiers = [m for m in self.body.modifiers if m.type == "ARMATURE"]
        assert [m.object for m in modifiers] == [self.arm]
        assert self.body.parent is self.arm
        bones = self.arm.data.bones
        assert all(bones[g.name].use_deform for g in self.body.vertex_groups)
        weights = _weights(self.body)
        assert len(weights) > 1000
        unweighted = [i for i, w in enumerate(weights) if not w]
        assert not unweighted, f"{len(unweighted)} vertices without weights"
        assert max(abs(sum(w.values()) - 1.0) for w in weights) < 1e-4

    def test_proportions_and_facing(self):
        """The body stands 1.75 m tall on Z = 0, faces -Y with its left at +X, and is left/right symmetric."""
        zs = [v.co.z for v in self.body.data.vertices]
        assert abs(max(zs) - 1.75) < 0.01, max(zs)
        assert abs(min(zs)) < 0.01, min(zs)
        bones = self.arm.data.bones
        assert bones["eye.L"].head_local.y < -0.05
        assert bones["hand.L"].head_local.x > 0.4
        for bone in (b for b in bones if b.name.endswith(".L")):
            other = bones[bone.name[:-2] + ".R"]
            for mine, theirs in ((bone.head_local, other.head_local), (bone.tail_local, other.tail_local)):
                assert (mine - Vector(mirror(theirs))).length < 1e-6, bone.name

    def test_local_axes_follow_the_convention(self):
        """Local Z points to where each joint flexes (forward for spine/arms, palm for hands/fingers, down for jaw)."""
        bones = self.arm.data.bones
        palm_left = tuple(-c for c in arm_frame()[2])
        palm = {"L": palm_left, "R": mirror(palm_left)}
        for name in ("spine", "chest", "neck", "head", "upper_arm.L", "forearm.R"):
            assert _dot(_axis(bones[name], 2), (0, -1, 0)) > 0.99, name
        for name in ("hand.L", "index.02.L", "pinky.03.R", "middle.01.R"):
            assert _dot(_axis(bones[name], 2), palm[name[-1]]) > 0.99, name
        assert _axis(bones["jaw"], 2)[2] < -0.5
        assert _axis(bones["eyelid_upper.R"], 2)[2] < -0.99

    def test_flexing_the_elbow_moves_the_hand_forward(self):
        """A +90 degree X rotation of forearm.L carries the left fingertips forward (-Y) and leaves the hips still."""
        weights = _weights(self.body)
        tips = [i for i, w in enumerate(weights) if w.get("index.03.L", 0) > 0.9]
        hips = [i for i, w in enumerate(weights) if w.get("hips", 0) > 0.99]
        before = _evaluated_coords(self.body)
        pose_bone = self.arm.pose.bones["forearm.L"]
        pose_bone.rotation_mode = "XYZ"
        pose_bone.rotation_euler = (math.radians(90), 0.0, 0.0)
        after = _evaluated_coords(self.body)
        assert tips
        assert hips
        forward = sum(before[i][1] - after[i][1] for i in tips) / len(tips)
        assert forward > 0.15, forward
        assert max(abs(before[i][k] - after[i][k]) for i in hips for k in range(3)) < 1e-6

    def test_bones_are_grouped_by_body_part(self):
        """Bones sit in one named group each: bone collections on Blender 4.0+, bone groups (and layers) on 3.x."""
        if bpy.app.version >= (4, 0, 0):
            groups = {c.name: {b.name for b in c.bones} for c in self.arm.data.collections}
        else:
            groups = {g.name: {p.name for p in self.arm.pose.bones if p.bone_group == g}
                      for g in self.arm.pose.bone_groups}
        assert sorted(groups) == sorted(COLLECTIONS), sorted(groups)
        assert sum(len(names) for names in groups.values()) == len(self.arm.data.bones)


class FixtureRigTest(BlenderTestCase):
    def _check(self, path, expected):
        armatures = import_rig(RIGS / path)
        assert len(armatures) == 1, armatures
        bones = armatures[0].data.bones
        detection = detect_map([b.name for b in bones])
        _report(path, detection)
        assert detection.name == expected, detection.scores
        assert detection.ok, detection.missing_required
        assert detection.fit == 1.0, f"map bones missing after import: {detection.missing}"
        for role in REQUIRED_ROLES & set(detection.mapped):
            assert detection.mapped[role] in bones
        check_order(detection.mapped, _parents(armatures[0]), path)  # the imported hierarchy agrees with the map

    def test_genea_geneva(self):
        """The GENEA Geneva FBX imports and resolves to the genea_geneva map with every map bone present."""
        self._check("genea_geneva/GenevaModel_v2_Tpose_Final.fbx", "genea_geneva")

    def test_genea_geneva_texture_fix(self):
        """The BVH:-prefixed GENEA FBX still resolves to the genea_geneva map through tolerant matching."""
        self._check("genea_geneva/GenevaModel_v2_Tpose_texture-fix.fbx", "genea_geneva")

    def test_robot_expressive(self):
        """RobotExpressive imports through glTF and resolves to the robot_expressive map."""
        self._check("robot_expressive/RobotExpressive.glb", "robot_expressive")

    def test_cesium_man(self):
        """CesiumMan imports through glTF and resolves to the cesium_man map."""
        self._check("cesium_man/CesiumMan.glb", "cesium_man")

    def test_rigged_figure(self):
        """RiggedFigure imports through glTF and resolves to the rigged_figure map, not CesiumMan's."""
        self._check("rigged_figure/RiggedFigure.glb", "rigged_figure")


class RigifyTest(BlenderTestCase):
    def setUp(self) -> None:
        super().setUp()
        enable_rigify()
        bpy.ops.object.armature_human_metarig_add()
        self.metarig = bpy.context.active_object

    def test_metarig(self):
        """Rigify's human metarig resolves to the rigify_metarig map with every map bone present."""
        detection = detect_map([b.name for b in self.metarig.data.bones])
        _report("Rigify human metarig", detection)
        assert (detection.name, detection.fit) == ("rigify_metarig", 1.0), (detection.scores, detection.missing)

    def test_generated_rig(self):
        """A rig generated from the metarig resolves to the rigify map, and every control it names exists."""
        bpy.ops.pose.rigify_generate()
        rig = next(o for o in bpy.data.objects if o.type == "ARMATURE" and o is not self.metarig)
        detection = detect_map([b.name for b in rig.data.bones])
        _report("Rigify generated rig", detection)
        assert (detection.name, detection.fit) == ("rigify", 1.0), (detection.scores, detection.missing)
        for role, control in detection.rigmap.controls.items():
            assert control in rig.pose.bones, role
        assert "IK_FK" in rig.pose.bones["upper_arm_parent.L"]
        check_order(detection.mapped, _parents(rig), "rigify")  # DEF- chains with their twist segments


class CommittedBlendTest(BlenderTestCase):
    @staticmethod
    def _snapshot() -> dict:
        arm = bpy.data.objects[NAME]
        body = bpy.data.objects[BODY_NAME]
        bones = {b.name: (b.parent.name if b.parent else None, b.length, [list(r) for r in b.matrix_local])
                 for b in arm.data.bones}
        groups = sorted(g.name for g in body.vertex_groups)
        return {"bones": bones, "vertices": len(body.data.vertices), "groups": groups}

    def test_matches_a_fresh_build(self):
        """The committed character.blend opens and equals a fresh build: same bones, lengths and rest matrices."""
        bpy.ops.wm.open_mainfile(filepath=str(BLEND), load_ui=False)
        committed = self._snapshot()
        assert COMMAND in bpy.data.texts["README"].as_string()
        reset()
        build()
        fresh = self._snapshot()
        assert sorted(committed["bones"]) == sorted(fresh["bones"])
        for name, (parent, length, matrix) in fresh["bones"].items():
            old_parent, old_length, old_matrix = committed["bones"][name]
            assert old_parent == parent, name
            assert abs(old_length - length) < 1e-5, (name, old_length, length)
            worst = max(abs(a - b) for row, old_row in zip(matrix, old_matrix, strict=True)
                        for a, b in zip(row, old_row, strict=True))
            assert worst < 1e-5, (name, worst)
        assert (committed["vertices"], committed["groups"]) == (fresh["vertices"], fresh["groups"])
        assert BLEND.stat().st_size < 3 * 1024 * 1024
