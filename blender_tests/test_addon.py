"""The add-on end to end: register it, generate from a 4 s clip onto the default character, check the bake.

Blender 3.4's Python has no torch, so there the operator goes through the worker process (the repository's
.venv/bin/python, found by discovery); the bpy 5.0 module runs the core in-process. The model is the reference
checkpoint with random weights (``sdt import-reference``), made once per run in a temporary folder that the
module removes at the end: fine for pipeline checks.
"""

from __future__ import annotations

import atexit
import math
import shutil
import subprocess
import tempfile
import time
import unittest
from pathlib import Path

import bpy
import numpy as np
from helpers import FIXTURES, REPO, BlenderTestCase
from mathutils import Quaternion

import addon
from addon import blender_compat
from addon.bake import bake_job, direct_pose
from addon.bake import takes as take_tracks
from rigs import default_character

AUDIO = FIXTURES / "speech" / "arctic" / "arctic_a0007.wav"
REFERENCE = FIXTURES.parent / "reference" / "sdt_bp_random.pth"  # ../shared/reference
_MODEL_DIR = Path(tempfile.mkdtemp(prefix="sdt_addon_test_model_"))
atexit.register(shutil.rmtree, _MODEL_DIR, True)  # at Blender's exit: unittest does not always tear modules down
MODEL = _MODEL_DIR / "ref.safetensors"
CHARACTER = default_character.BLEND
ARMATURE = default_character.NAME
START = 11


def _ensure_model() -> None:
    if MODEL.is_file():
        return
    sdt = REPO / ".venv" / "bin" / "sdt"
    subprocess.run([str(sdt), "import-reference", str(REFERENCE), "--speaker", "oliver", "-o", str(MODEL)],
                   check=True, capture_output=True, timeout=600)


def _counts() -> tuple:
    constraints = sum(len(pb.constraints) for o in bpy.data.objects if o.pose for pb in o.pose.bones)
    return (len(bpy.data.objects), len(bpy.data.actions), constraints, len(bpy.data.sounds),
            bpy.context.scene.frame_start, bpy.context.scene.frame_end)


class _Captured:
    """Keeps the lifted take of each bake the operator runs (the operator deletes its files), and its time."""

    def __init__(self) -> None:
        self.lifted = []
        self.seconds = []
        self._orig = bake_job.BakeJob.run

    def __enter__(self):
        capture = self

        def wrapped(job):
            start = time.perf_counter()
            out = capture._orig(job)
            capture.seconds.append(time.perf_counter() - start)
            capture.lifted.append(job.lifted)
            return out

        bake_job.BakeJob.run = wrapped
        return self

    def __exit__(self, *exc) -> None:
        bake_job.BakeJob.run = self._orig


class AddonTestCase(BlenderTestCase):
    @classmethod
    def setUpClass(cls) -> None:
        _ensure_model()

    def setUp(self) -> None:
        super().setUp()
        if not hasattr(bpy.types.Scene, "sdt"):
            addon.register()
            self.addCleanup(addon.unregister)

    def load_character(self) -> bpy.types.Object:
        bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
        if not hasattr(bpy.types.Scene, "sdt"):  # loading a file keeps registered classes; be safe anyway
            addon.register()
            self.addCleanup(addon.unregister)
        scene = bpy.context.scene
        scene.render.fps, scene.render.fps_base = 24, 1.0
        settings = scene.sdt
        settings.audio_path = str(AUDIO)
        settings.model_path = str(MODEL)
        settings.start_frame = START
        obj = bpy.data.objects[ARMATURE]
        bpy.context.view_layer.objects.active = obj
        return obj

    def generate(self, **settings) -> set:
        for key, value in settings.items():
            setattr(bpy.context.scene.sdt, key, value)
        return bpy.ops.sdt.generate_gestures()


def _evaluated(obj, frames, roles) -> dict:
    out = {role: [] for role in roles}
    for frame in frames:
        bpy.context.scene.frame_set(frame)
        for role in roles:
            out[role].append(np.array(obj.pose.bones[role].head))
    return {role: np.array(v) for role, v in out.items()}


def _curve_values(action) -> np.ndarray:
    values = []
    for curve in blender_compat.fcurves(action):
        co = [0.0] * (2 * len(curve.keyframe_points))
        curve.keyframe_points.foreach_get("co", co)
        values.append(np.array(co[1::2]))
    return np.concatenate(values) if values else np.zeros(0)


def _action_signature(action) -> dict:
    out = {}
    for curve in blender_compat.fcurves(action):
        co = [0.0] * (2 * len(curve.keyframe_points))
        curve.keyframe_points.foreach_get("co", co)
        out[(curve.data_path, curve.array_index)] = np.array(co)
    return out


class GenerateTest(AddonTestCase):
    def test_generate_bakes_one_action_that_follows_the_lifted_take(self):
        """FINISHED; a new named take on the NLA, the prior action still active; wrists on target; lengths kept;
        jaw follows; clean."""
        obj = self.load_character()
        prior = blender_compat.new_action("user animation", obj)
        blender_compat.assign_action(obj, prior)
        lengths = {b.name: b.length for b in obj.data.bones}
        objects_before = {o.name for o in bpy.data.objects}
        with _Captured() as cap:
            result = self.generate(take_mode="TEMPLATE", template_index=0)
        assert result == {"FINISHED"}, result
        print(f"\n    bake of {cap.lifted[0].num_frames} frames: {cap.seconds[0]:.2f} s", end=" ")
        lifted = cap.lifted[0]
        assert abs(lifted.fps - 24.0) < 1e-9
        action = take_tracks.newest_take(obj).action
        assert action.name == "arctic_a0007 row 0", action.name
        assert obj.animation_data.action is prior  # layered over it, never replaced
        assert not prior.use_fake_user
        assert sorted(a.name for a in bpy.data.actions) == ["arctic_a0007 row 0", "user animation"]
        assert {o.name for o in bpy.data.objects} == objects_before  # no helper empties left
        assert sum(len(pb.constraints) for pb in obj.pose.bones) == 0
        assert {b.name: b.length for b in obj.data.bones} == lengths
        values = _curve_values(action)
        assert values.size > 0
        assert np.isfinite(values).all()
        n = lifted.num_frames
        frames = range(START, START + n)
        roles = ["upper_arm.R", "forearm.R", "hand.R", "upper_arm.L", "forearm.L", "hand.L"]
        got = _evaluated(obj, frames, roles)
        rig = lifted.rig
        for s, side in enumerate("RL"):
            arm = rig.upper_arms[s] + rig.forearms[s]
            reach = np.linalg.norm(lifted.wrist[:, s] - np.array(rig.shoulders[s]), axis=1)
            reachable = reach <= arm * 0.999
            assert reachable.mean() > 0.5, reachable.mean()
            err = np.linalg.norm(got[f"hand.{side}"] - lifted.wrist[:, s], axis=1)
            assert err[reachable].max() < 0.02 * arm, (side, err[reachable].max() / arm)
            fore = np.linalg.norm(got[f"hand.{side}"] - got[f"forearm.{side}"], axis=1)
            upper = np.linalg.norm(got[f"forearm.{side}"] - got[f"upper_arm.{side}"], axis=1)
            assert np.allclose(fore, rig.forearms[s], atol=1e-4)
            assert np.allclose(upper, rig.upper_arms[s], atol=1e-4)
        jaw = []
        for frame in frames:
            bpy.context.scene.frame_set(frame)
            q = obj.pose.bones["jaw"].rotation_quaternion
            jaw.append(2.0 * math.atan2(q.x, q.w))
        assert np.std(lifted.jaw) > 1e-4
        assert np.corrcoef(jaw, lifted.jaw)[0, 1] > 0.9
        # the head turns as lifted (the neck carrying part of it), within half a degree at every frame
        rest_head = obj.data.bones["head"].matrix_local.to_quaternion()
        rest_neck = obj.data.bones["neck"].matrix_local.to_quaternion()
        neck_turn, head_turn = [], []
        for i, frame in enumerate(frames):
            bpy.context.scene.frame_set(frame)
            turn = obj.pose.bones["head"].matrix.to_quaternion() @ rest_head.inverted()
            want = Quaternion(tuple(lifted.head_quaternion[i]))
            assert math.degrees(turn.rotation_difference(want).angle) < 0.5, (frame, turn, want)
            neck_turn.append((obj.pose.bones["neck"].matrix.to_quaternion() @ rest_neck.inverted()).angle)
            head_turn.append(want.angle)
        # the neck carries its share of the turn (direct_pose.NECK_SHARE), so it moves with the head
        assert np.allclose(neck_turn, direct_pose.NECK_SHARE * np.array(head_turn), atol=math.radians(0.5))
        assert max(head_turn) > math.radians(1.0)
        strips = list(blender_compat.sequencer_strips(bpy.context.scene))
        assert len(strips) == 1
        assert strips[0].frame_start == START
        assert Path(bpy.path.abspath(strips[0].sound.filepath)).resolve() == AUDIO.resolve()
        scene = bpy.context.scene
        assert scene.frame_end >= START + n - 1

    def test_templates_differ_and_seeds_repeat(self):
        """Two templates give different takes; the same seed gives the same take; names never collide; a random
        take holds one row, or drifts from row to row (the default; here every ~1.5 s, since the default ~4 s hold
        can outlast this 4 s speech)."""
        obj = self.load_character()
        takes = []
        runs = ({"take_mode": "TEMPLATE", "template_index": 0}, {"take_mode": "TEMPLATE", "template_index": 1},
                {"take_mode": "RANDOM", "seed": 5, "style_drift": False},
                {"take_mode": "RANDOM", "seed": 5, "style_drift": False},
                {"take_mode": "RANDOM", "seed": 5, "style_drift": True, "drift_hold": 1.5})
        with _Captured() as cap:
            for settings in runs:
                assert self.generate(**settings) == {"FINISHED"}
                takes.append(take_tracks.newest_take(obj).action)
        names = [a.name for a in takes]
        assert names[:2] == ["arctic_a0007 row 0", "arctic_a0007 row 1"], names
        assert names[2].startswith("arctic_a0007 row "), names
        assert names[2].endswith(" seed 5"), names
        assert names[3] == names[2] + ".001", names  # the same take again: a new action, nothing replaced
        assert names[4] == "arctic_a0007 drift 1.5 seed 5", names
        assert [t.track.name for t in take_tracks.find_takes(obj)] == names  # each take kept on its own track
        lifted = cap.lifted
        assert np.abs(lifted[0].wrist - lifted[1].wrist).max() > 1e-3
        assert np.array_equal(lifted[2].wrist, lifted[3].wrist)
        assert np.array_equal(lifted[2].head_quaternion, lifted[3].head_quaternion)
        a, b = _action_signature(takes[0]), _action_signature(takes[1])
        assert a.keys() == b.keys()
        assert max(np.abs(a[k] - b[k]).max() for k in a) > 1e-3
        c, d = _action_signature(takes[2]), _action_signature(takes[3])
        assert c.keys() == d.keys()
        # the same take bakes to the same keys up to float32 noise of the visual-keying decomposition (~1e-5)
        assert max(np.abs(c[k] - d[k]).max() for k in c) < 1e-4
        # the drift starts at the seed's row and then moves on to others (its record keeps the rows and change
        # times); the baked take then differs from the one-template take. (Not frame by frame from the first
        # change on only: the lifting sizes the arms and smooths over the whole take.)
        assert len(lifted[4].wrist) == len(lifted[2].wrist)
        drift = take_tracks.TakeRecord.of(takes[4]).template
        assert drift["rows"][0] == take_tracks.TakeRecord.of(takes[2]).template["row"], drift
        assert len(drift["rows"]) >= 2, drift
        assert drift["rows"][1] != drift["rows"][0], drift
        assert 0 < drift["changes_s"][0] < lifted[4].num_frames / bpy.context.scene.render.fps, drift
        assert np.abs(lifted[4].wrist - lifted[2].wrist).max() > 1e-3


class ErrorTest(AddonTestCase):
    def assert_refused(self, fragment: str) -> None:
        before = _counts()
        try:
            bpy.ops.sdt.generate_gestures()
        except RuntimeError as exc:  # background Blender turns an ERROR report into RuntimeError
            message = str(exc)
        else:
            message = ""
        assert fragment in message, message
        assert _counts() == before

    def test_no_armature(self):
        bpy.context.scene.sdt.audio_path = str(AUDIO)
        self.assert_refused("no armature")

    def test_wrong_object_type(self):
        mesh = bpy.data.objects.new("Box", bpy.data.meshes.new("Box"))
        bpy.context.scene.collection.objects.link(mesh)
        bpy.context.view_layer.objects.active = mesh
        bpy.context.scene.sdt.audio_path = str(AUDIO)
        self.assert_refused("mesh with no armature")

    def test_a_selected_mesh_stands_for_its_armature(self):
        """The character's mesh selected (as a user clicks on the body) generates onto the armature it deforms."""
        from addon.ui.generate_operator import collect_settings

        self.load_character()
        body = bpy.data.objects[default_character.BODY_NAME]
        for obj in bpy.context.view_layer.objects:
            obj.select_set(obj is body)
        bpy.context.view_layer.objects.active = body
        settings, detection = collect_settings(bpy.context)
        self.assertEqual(settings.armature, ARMATURE)
        self.assertTrue(detection.ok)

    def test_missing_required_bones(self):
        arm = bpy.data.objects.new("Stick", bpy.data.armatures.new("Stick"))
        bpy.context.scene.collection.objects.link(arm)
        bpy.context.view_layer.objects.active = arm
        bpy.ops.object.mode_set(mode="EDIT")
        bone = arm.data.edit_bones.new("Bone")
        bone.head, bone.tail = (0, 0, 0), (0, 0, 1)
        bpy.ops.object.mode_set(mode="OBJECT")
        bpy.context.scene.sdt.audio_path = str(AUDIO)
        self.assert_refused("lacks required bones")

    def test_missing_audio(self):
        self.load_character()
        bpy.context.scene.sdt.audio_path = "/nonexistent/speech.wav"
        self.assert_refused("audio file not found")

    def test_missing_model(self):
        self.load_character()
        bpy.context.scene.sdt.model_path = "/nonexistent/model.safetensors"
        self.assert_refused("model file not found")

    def test_unreadable_audio_fails_in_the_core_and_changes_nothing(self):
        obj = self.load_character()
        bad = Path(bpy.app.tempdir or tempfile.gettempdir()) / "sdt_not_audio.wav"
        bad.write_bytes(b"this is not a wav file" * 10)
        self.addCleanup(bad.unlink, True)
        bpy.context.scene.sdt.audio_path = str(bad)
        self.assert_refused("generation failed")
        assert obj.animation_data is None or obj.animation_data.action is None


if __name__ == "__main__":
    unittest.main()
