"""addon/bake/bridge.py drives the trunk, the clavicles, the eyelids and the brows, and the arms still reach their
targets.

One test bakes a made-up take with a known lean, head turn, shrug, blinks and brow raises onto the default
character and measures each in the evaluated pose; one generates from real speech (the reference model with random
weights, as in test_addon) and measures how far the upper arms' heads are from the lifted shoulders, with and
without the clavicles.
"""

from __future__ import annotations

import math
from pathlib import Path

import bpy
import numpy as np
from helpers import REPO, BlenderTestCase
from mathutils import Quaternion, Vector
from test_addon import START, AddonTestCase, _Captured

from addon.bake import bridge, direct_pose
from rigs import default_character

CHARACTER = default_character.BLEND
N = 24


def _wave(amp_deg, freq=1.0, phase=0.0, n: int = N) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    return np.deg2rad(amp_deg) * np.sin(2 * np.pi * freq * t + phase)


def in_armature(obj, rigmap, lifted):
    """A lifted take (rig space) in the armature's own space, where the baked bones are measured."""
    from addon.bake import rig_geometry
    from sdt_core.lifting.rig_frame import to_armature

    return to_armature(lifted, rig_geometry.frame_rotation(obj, rigmap))


def _made_up_take(obj, rigmap, n: int = N):
    """A take whose trunk leans, head turns, shoulders shrug on top of the lean, eyes blink and brows raise.

    Built in the armature's space (around its posed shoulders), handed over in rig space as the core's are.
    """
    from addon.bake import rig_geometry
    from sdt_core.lifting import LiftedTake
    from sdt_core.lifting.posing import pose_upper_body
    from sdt_core.lifting.rig_frame import to_armature
    from sdt_core.lifting.rotations import euler_to_quaternion

    rig = bridge.measure_rig(obj, rigmap)
    torso = np.stack([_wave(8.0, n=n), _wave(6.0, phase=1.0, n=n), _wave(4.0, phase=2.0, n=n)], axis=-1)
    head = np.stack([_wave(15.0, phase=0.5, n=n), _wave(-8.0, n=n), _wave(5.0, phase=1.5, n=n)], axis=-1)
    torso_q, head_q = euler_to_quaternion(torso), euler_to_quaternion(head)
    carried = pose_upper_body(direct_pose.rest_chain(obj, rigmap), head_q, torso_q, None).heads
    shoulder = np.stack([carried["upper_arm.R"], carried["upper_arm.L"]], axis=1)
    shoulder[:, :, 2] += 0.015 * np.sin(np.linspace(0.0, 4.0, n))[:, None] * np.array([1.0, -1.0])  # a shrug
    bend = np.array([0.0, -0.6, -0.8])  # upper arm down and forward, forearm forward: reachable, bent elbows
    elbow = shoulder + rig.upper_arms[0] * bend
    wrist = elbow + rig.forearms[0] * np.array([0.0, -1.0, 0.0])
    pole = elbow + np.array([0.0, 0.3, 0.0])
    blink = np.clip(np.sin(np.linspace(0.0, 3.0, n)), 0.0, 1.0)
    made = LiftedTake(fps=24.0, rig=rig, shoulder=shoulder, elbow=elbow, wrist=wrist, elbow_pole=pole,
                      head_rotation=head, head_quaternion=head_q, jaw=np.zeros(n),
                      finger_curl=np.zeros((n, 2, 5, 3)), eyelids=np.stack([blink, 0.5 * blink], axis=-1),
                      brows=np.stack([1.0 - blink, blink], axis=-1), arm_depth_sign=np.ones((n, 2, 2), np.int8),
                      torso_rotation=torso, torso_quaternion=torso_q)
    return to_armature(made, rig_geometry.frame_rotation(obj, rigmap).T)  # armature -> rig space


def _turn(obj, name: str) -> Quaternion:
    """A pose bone's rotation in armature space relative to its rest (the 'world turn')."""
    return obj.pose.bones[name].matrix.to_quaternion() @ obj.data.bones[name].matrix_local.to_quaternion().inverted()


def _degrees(a: Quaternion, b) -> float:
    return math.degrees(a.rotation_difference(Quaternion(tuple(b))).angle)


class UpperBodyTest(BlenderTestCase):
    def test_lean_head_clavicles_lids_and_brows_follow_the_take(self):
        """Chest at the torso turn and head at the head turn (0.5 deg), upper arms on the lifted shoulders (2 mm),
        wrists on target (2 % of the arm), lids and brows as keyed; no helper left."""
        bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
        obj = bpy.data.objects["SDT_Character"]
        rigmap = bridge.resolve_rigmap(obj)
        lifted = _made_up_take(obj, rigmap)
        rest_brow = {side: Vector(obj.data.bones[f"brow.{side}"].head_local) for side in "RL"}
        action = bridge.apply_lifted(obj, rigmap, lifted, start_frame=1, action_name="lean")
        assert obj.animation_data.action == action
        assert not any(o.name.startswith(bridge.HELPER_PREFIX) for o in bpy.data.objects)
        baked = {c.data_path.split('"')[1] for c in _fcurves(action)}
        assert {"spine", "chest", "shoulder.L", "shoulder.R", "eyelid_upper.L", "brow.R"} <= baked
        lift = direct_pose.amount(rigmap, "brow") * lifted.rig.shoulder_width
        lid_full = math.radians(direct_pose.amount(rigmap, "eyelid"))
        worst = {"chest": 0.0, "head": 0.0, "shoulder": 0.0, "wrist": 0.0, "lid": 0.0, "brow": 0.0}
        for i in range(N):
            bpy.context.scene.frame_set(1 + i)
            worst["chest"] = max(worst["chest"], _degrees(_turn(obj, "chest"), lifted.torso_quaternion[i]))
            worst["head"] = max(worst["head"], _degrees(_turn(obj, "head"), lifted.head_quaternion[i]))
            for s, side in enumerate("RL"):
                shoulder = Vector(obj.pose.bones[f"upper_arm.{side}"].head)
                worst["shoulder"] = max(worst["shoulder"], (shoulder - Vector(lifted.shoulder[i, s])).length)
                wrist = Vector(obj.pose.bones[f"hand.{side}"].head)
                worst["wrist"] = max(worst["wrist"], (wrist - Vector(lifted.wrist[i, s])).length)
                lid = obj.pose.bones[f"eyelid_upper.{side}"].rotation_quaternion
                lid_angle = 2.0 * math.atan2(lid.x, lid.w)
                worst["lid"] = max(worst["lid"], abs(lid_angle - lid_full * lifted.eyelids[i, s]))
                brow = obj.pose.bones[f"brow.{side}"]
                up = Vector(obj.data.bones[f"brow.{side}"].matrix_local.col[1][:3])
                rest = _turn(obj, "head") @ (rest_brow[side] - Vector(obj.data.bones["head"].head_local))
                moved = Vector(brow.head) - Vector(obj.pose.bones["head"].head) - rest
                worst["brow"] = max(worst["brow"], abs(moved.length - lift * lifted.brows[i, s]))
                assert moved.length < 1e-6 or moved.normalized().dot(_turn(obj, "head") @ up) > 0.999
        print(f"\n    worst: {', '.join(f'{k} {v:.5f}' for k, v in worst.items())}", end=" ")
        arm = lifted.rig.upper_arms[0] + lifted.rig.forearms[0]
        assert worst["chest"] < 0.5, worst
        assert worst["head"] < 0.5, worst
        assert worst["shoulder"] < 0.002, worst  # the shrug's radial part: a clavicle cannot stretch
        assert worst["wrist"] < 0.02 * arm, worst
        assert worst["lid"] < 1e-4, worst
        assert worst["brow"] < 1e-5, worst


def _fcurves(action):
    from addon import blender_compat

    return blender_compat.fcurves(action)


class AmountsTest(BlenderTestCase):
    def test_a_maps_amounts_scale_the_lids_and_the_jaw(self):
        """A user's map with "amounts" {eyelid: 35, jaw: 0.5}: the lids turn 35 deg at a full closure and the jaw
        opens half the lifted angle, measured on the baked rig."""
        import json
        import shutil
        import tempfile

        bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
        obj = bpy.data.objects["SDT_Character"]
        data = json.loads((REPO / "rigs" / "maps" / "default.json").read_text())
        data["amounts"] = {"eyelid": 35.0, "jaw": 0.5}
        path = Path(tempfile.mkdtemp(prefix="sdt_amounts_")) / "mine.json"
        self.addCleanup(shutil.rmtree, path.parent, True)
        path.write_text(json.dumps(data))
        rigmap = bridge.resolve_rigmap(obj, "FILE", path=str(path))
        lifted = _made_up_take(obj, rigmap)
        lifted.jaw[:] = np.linspace(0.0, 0.3, N)
        bridge.apply_lifted(obj, rigmap, lifted, start_frame=1, action_name="amounts")
        worst_lid = worst_jaw = 0.0
        for i in range(N):
            bpy.context.scene.frame_set(1 + i)
            lid = obj.pose.bones["eyelid_upper.R"].rotation_quaternion
            worst_lid = max(worst_lid, abs(2.0 * math.atan2(lid.x, lid.w) - math.radians(35.0) * lifted.eyelids[i, 0]))
            jaw = obj.pose.bones["jaw"].rotation_quaternion
            worst_jaw = max(worst_jaw, abs(2.0 * math.atan2(jaw.x, jaw.w) - 0.5 * lifted.jaw[i]))
        print(f"\n    lid error {math.degrees(worst_lid):.4f} deg, jaw {math.degrees(worst_jaw):.4f} deg", end=" ")
        assert worst_lid < math.radians(0.1), worst_lid
        assert worst_jaw < math.radians(0.1), worst_jaw
        assert max(lifted.eyelids[:, 0]) > 0.9  # the take really closes the lid


class UpperBodyGenerateTest(AddonTestCase):
    def test_real_speech_keeps_the_upper_arms_on_the_lifted_shoulders(self):
        """On real speech the upper arms' heads are off the lifted shoulders only along the clavicle (which cannot
        stretch; 0.5 mm otherwise), closer on average than the rest pose, with the wrists on target and the trunk
        leaning within its limits."""
        obj = self.load_character()
        rest = np.array([obj.data.bones[f"upper_arm.{side}"].head_local for side in "RL"])
        with _Captured() as cap:
            assert self.generate(take_mode="TEMPLATE", template_index=0) == {"FINISHED"}
        lifted = cap.lifted[0]
        n = lifted.num_frames
        heads, wrists, clav, chest = (np.zeros((n, 2, 3)), np.zeros((n, 2, 3)), np.zeros((n, 2, 3)), np.zeros(n))
        for i in range(n):
            bpy.context.scene.frame_set(START + i)
            for s, side in enumerate("RL"):
                heads[i, s] = obj.pose.bones[f"upper_arm.{side}"].head
                wrists[i, s] = obj.pose.bones[f"hand.{side}"].head
                clav[i, s] = obj.pose.bones[f"shoulder.{side}"].head
            chest[i] = math.degrees(_turn(obj, "chest").angle)
        before = np.linalg.norm(rest[None] - lifted.shoulder, axis=-1)
        after = np.linalg.norm(heads - lifted.shoulder, axis=-1)
        radial = np.abs(np.linalg.norm(lifted.shoulder - clav, axis=-1) - np.linalg.norm(heads - clav, axis=-1))
        wrist = np.linalg.norm(wrists - lifted.wrist, axis=-1)
        arm = lifted.rig.upper_arms[0] + lifted.rig.forearms[0]
        reach = np.linalg.norm(lifted.wrist - lifted.shoulder, axis=-1) <= 0.999 * (lifted.rig.upper_arms
                                                                                   + lifted.rig.forearms)
        lean = np.rad2deg(np.ptp(lifted.torso_rotation, axis=0))
        non_radial = np.sqrt(np.maximum(after**2 - radial**2, 0.0))
        print(f"\n    shoulder off: rest max {before.max() * 1000:.2f} mm (mean {before.mean() * 1000:.2f}), "
              f"driven max {after.max() * 1000:.2f} mm (mean {after.mean() * 1000:.2f}, non-radial max "
              f"{non_radial.max() * 1000:.2f}); wrist max {wrist[reach].max() * 1000:.2f} mm "
              f"({wrist[reach].max() / arm:.4%} of the arm); lean range yaw/pitch/roll {lean.round(2).tolist()} deg; "
              f"chest turn max {chest.max():.2f} deg", end=" ")
        assert non_radial.max() < 0.0005
        assert after.mean() < before.mean(), (after.mean(), before.mean())
        assert reach.mean() > 0.5
        assert wrist[reach].max() < 0.02 * arm
        assert chest.max() > 0.1
        assert chest.max() < 20.0
