"""USD export from Blender: the SDT UsdSkel writer in both Blenders, Blender's own exporter and re-import in 4.1+.

The written file is read back with UsdSkel (``python -m sdt_core usd-inspect --json --check``, run with the core's
Python, because Blender 3.4 has no pxr) and compared with Blender's evaluated pose at sampled frames.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import tempfile
import unittest
from pathlib import Path

import bpy
import numpy as np
from helpers import FIXTURES, REPO, BlenderTestCase
from mathutils import Euler

import addon
from addon import blender_compat
from addon.core_link import discovery
from addon.usd import export, skel_extract
from rigs import default_character
from sdt_core.usdskel import usd_identifier

CHARACTER = default_character.BLEND
ARMATURE = default_character.NAME
AUDIO = FIXTURES / "speech" / "arctic" / "arctic_a0007.wav"
FRAMES = (1, 7, 12)
TOLERANCE = 1e-4
POSED = {  # bone -> euler (radians) at the last frame; frame 1 is the rest pose
    "upper_arm.L": (0.3, -0.6, 0.4), "forearm.L": (0.9, 0.0, 0.1), "hand.R": (-0.4, 0.2, 0.5),
    "upper_arm.R": (-0.2, 0.5, -0.7), "head": (0.2, -0.3, 0.15), "jaw": (0.35, 0.0, 0.0),
    "index.02.L": (0.8, 0.0, 0.0), "chest": (0.1, 0.05, -0.1),
}


def inspect_usd(path: Path, frames=FRAMES, check: bool = True) -> dict:
    """``sdt usd-inspect`` in the core's Python (it has usd-core); the JSON it prints."""
    python = discovery.find_core_python("")
    cmd = [python, "-m", "sdt_core", "usd-inspect", str(path), "--json",
           "--frames", ",".join(str(f) for f in frames)] + (["--check"] if check else [])
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=str(REPO))
    if proc.returncode != 0:
        raise AssertionError(f"usd-inspect failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return json.loads(proc.stdout)


def _frame_key(data: dict, frame: int):
    for key in (str(frame), f"{float(frame)}", frame, float(frame)):
        if key in data:
            return data[key]
    raise KeyError(f"frame {frame} not in {sorted(data)[:5]}")


class UsdExportTest(BlenderTestCase):
    def setUp(self) -> None:
        super().setUp()
        bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
        if not hasattr(bpy.types.Scene, "sdt"):
            addon.register()
            self.addCleanup(addon.unregister)
        scene = bpy.context.scene
        scene.render.fps, scene.render.fps_base = 24, 1.0
        scene.frame_start, scene.frame_end = 1, 12
        self.obj = bpy.data.objects[ARMATURE]
        # a non-trivial object transform: the SkelRoot must carry it
        self.obj.location = (0.4, -1.2, 0.1)
        self.obj.rotation_euler = Euler((0.0, 0.0, math.radians(30.0)))
        self.obj.scale = (1.25, 1.25, 1.25)
        self.action = blender_compat.new_action("talk take", self.obj)
        blender_compat.assign_action(self.obj, self.action)
        for name, angles in POSED.items():
            pbone = self.obj.pose.bones[name]
            pbone.rotation_mode = "XYZ"
            for frame, scale in ((1, 0.0), (7, 0.5), (12, 1.0)):
                pbone.rotation_euler = [a * scale for a in angles]
                pbone.keyframe_insert("rotation_euler", frame=frame, group=name)
        # a constraint the evaluated pose includes and an F-curve reader would miss
        con = self.obj.pose.bones["hand.L"].constraints.new("COPY_ROTATION")
        con.target, con.subtarget, con.influence = self.obj, "forearm.R", 0.5
        strip = blender_compat.sequencer_strips(scene).new_sound("speech", str(AUDIO), 1, 1)
        self.assertIsNotNone(strip)
        self.tmp = Path(tempfile.mkdtemp(prefix="sdt_usd_test_"))
        self.addCleanup(shutil.rmtree, self.tmp, True)

    def _evaluated(self, frames=FRAMES) -> dict:
        out = {}
        for frame in frames:
            bpy.context.scene.frame_set(frame)
            out[frame] = {pb.name: np.array(pb.matrix) for pb in self.obj.pose.bones}
        return out

    def test_sdt_writer_matches_blenders_evaluated_pose(self):
        """ComplianceChecker passes; UsdSkel joint transforms equal the evaluated pose within 1e-4; fps, audio."""
        path = self.tmp / "character.usda"
        seen: list[tuple[int, int]] = []
        result = export.export_usd(self.obj, path, progress=lambda done, total: seen.append((done, total)))
        self.assertEqual((result.frame_start, result.frame_end), (1, 12))
        self.assertEqual(seen[-1], (12, 12))  # progress follows the frames sampled
        self.assertEqual(sorted(seen), seen)
        self.assertTrue(path.is_file())
        info = inspect_usd(path)
        self.assertFalse(info["compliance"]["failed_checks"] or info["compliance"]["errors"], info["compliance"])
        self.assertEqual(info["fps"], 24.0)
        self.assertEqual((info["start"], info["end"]), (1.0, 12.0))
        self.assertEqual(info["up_axis"], "Z")
        self.assertEqual(len(info["joint_order"]), len(self.obj.data.bones))
        np.testing.assert_allclose(np.array(info["root_world"]), np.array(self.obj.matrix_world), atol=TOLERANCE)
        expected = self._evaluated()
        worst = 0.0
        for frame in FRAMES:
            got = _frame_key(info["skel_transforms"], frame)
            for bone, matrix in expected[frame].items():
                worst = max(worst, float(np.abs(np.array(got[bone]) - matrix).max()))
        print(f"\n    UsdSkel vs evaluated pose: max |diff| {worst:.2e} over {len(expected[1])} joints", end=" ")
        self.assertLess(worst, TOLERANCE)
        meshes = skel_extract.skinned_meshes(self.obj)
        self.assertGreater(len(meshes), 0)
        self.assertEqual(len(info["meshes"]), len(meshes))
        audio = info["audio"]
        self.assertIsNotNone(audio)
        self.assertEqual(Path(audio["resolved"]).resolve(), AUDIO.resolve())
        self.assertEqual(audio["start_time"], 1.0)

    def test_skinned_points_follow_the_bones(self):
        """UsdSkel skinning of the exported mesh at the last frame matches Blender's deformed mesh."""
        path = self.tmp / "character.usdc"
        export.export_usd(self.obj, path)
        info = inspect_usd(path, frames=(12,), check=False)
        bpy.context.scene.frame_set(12)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        to_armature = np.array(self.obj.matrix_world.inverted())
        for mesh_info in info["meshes"]:
            obj = next(o for o in skel_extract.skinned_meshes(self.obj) if usd_identifier(o.name) == mesh_info["name"])
            evaluated = obj.evaluated_get(depsgraph).to_mesh()
            co = np.empty(len(evaluated.vertices) * 3)
            evaluated.vertices.foreach_get("co", co)
            world = np.array(obj.matrix_world)
            co = co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3]
            blender_points = co @ to_armature[:3, :3].T + to_armature[:3, 3]
            obj.evaluated_get(depsgraph).to_mesh_clear()
            skinned = np.array(_frame_key(mesh_info["skinned_points"], 12))
            self.assertEqual(skinned.shape, blender_points.shape)
            # Blender blends matrices like UsdSkel's linear blend skinning; weights are renormalised to 4 influences
            error = float(np.abs(skinned - blender_points).max())
            print(f"\n    {mesh_info['name']}: UsdSkel skinning vs Blender's deformed mesh {error:.2e} m", end=" ")
            self.assertLess(error, 2e-3, mesh_info["name"])

    def test_errors_name_the_problem_and_keep_existing_files(self):
        keep = self.tmp / "keep.usda"
        keep.write_text("precious")
        body = next(o for o in bpy.data.objects if o.type == "MESH")
        with self.assertRaisesRegex(export.UsdExportError, "armature"):
            export.export_usd(body, keep)
        with self.assertRaisesRegex(export.UsdExportError, r"\.usd"):
            export.export_usd(self.obj, self.tmp / "character.fbx")
        with self.assertRaisesRegex(export.UsdExportError, "empty frame range"):
            export.export_usd(self.obj, keep, frame_range=(10, 5))
        with self.assertRaisesRegex(RuntimeError, "armature"):
            bpy.ops.sdt.export_usd(filepath=str(keep), armature=body.name)
        self.assertEqual(keep.read_text(), "precious")
        self.assertEqual(sorted(p.name for p in self.tmp.iterdir()), ["keep.usda"])

    def test_operator_writes_the_file(self):
        path = self.tmp / "op.usd"
        self.assertEqual(bpy.ops.sdt.export_usd(filepath=str(path), armature=ARMATURE), {"FINISHED"})
        info = inspect_usd(path, frames=(7,))
        self.assertFalse(info["compliance"]["failed_checks"] or info["compliance"]["errors"], info["compliance"])

    @unittest.skipUnless(export.blender_exporter_available(), "Blender's USD exporter writes armatures in 4.1+")
    def test_blender_exporter_is_offered(self):
        path = self.tmp / "blender.usd"
        result = export.export_usd(self.obj, path, writer="BLENDER")
        self.assertEqual(result.writer, "BLENDER")
        info = inspect_usd(path, frames=(7,), check=False)
        self.assertEqual(len(info["joint_order"]), len(self.obj.data.bones))

    @unittest.skipUnless(blender_compat.has_operator("wm", "usd_import"), "this Blender has no USD importer")
    def test_the_file_opens_again_in_blenders_importer(self):
        """Blender's USD importer reads the SDT file back: same bones, animated, same pose at sampled frames."""
        path = self.tmp / "roundtrip.usdc"
        export.export_usd(self.obj, path, include_audio=False)
        expected = {f: {n: m @ np.array([0, 0, 0, 1.0]) for n, m in pose.items()} for f, pose in
                    self._evaluated().items()}
        world = np.array(self.obj.matrix_world)
        before = set(bpy.data.objects)
        self.assertEqual(bpy.ops.wm.usd_import(filepath=str(path), import_skeletons=True), {"FINISHED"})
        imported = [o for o in bpy.data.objects if o not in before and o.type == "ARMATURE"]
        self.assertEqual(len(imported), 1)
        arm = imported[0]
        self.assertEqual(len(arm.data.bones), len(self.obj.data.bones))
        self.assertIsNotNone(arm.animation_data and arm.animation_data.action)
        names = {b.name.replace(".", "_"): b.name for b in self.obj.data.bones}
        worst = 0.0
        for frame in FRAMES:
            bpy.context.scene.frame_set(frame)
            iw = np.array(arm.matrix_world)
            for pb in arm.pose.bones:
                original = names.get(pb.name, pb.name)
                got = iw @ np.array([*pb.head, 1.0])
                want = world @ expected[frame][original]
                worst = max(worst, float(np.abs(got[:3] - want[:3]).max()))
        print(f"\n    re-imported bone heads vs original: max |diff| {worst:.2e} m", end=" ")
        self.assertLess(worst, TOLERANCE)
