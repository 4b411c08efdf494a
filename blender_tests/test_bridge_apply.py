"""addon/bake/bridge.py: measuring the rig, rollback on failure and unique action names, without a model."""

from __future__ import annotations

import bpy
import numpy as np
from helpers import BlenderTestCase

from addon import blender_compat
from addon.bake import bake_job, bridge
from rigs import default_character

CHARACTER = default_character.BLEND


def _fake_lifted(obj, rigmap, frames: int = 6):
    """A small LiftedTake on the rig: elbows bent forward, the jaw opening, a nod; enough to exercise the bake."""
    from sdt_core.lifting import LiftedTake

    rig = bridge.measure_rig(obj, rigmap)
    sh = np.array(rig.shoulders)  # (2, 3)
    t = np.linspace(0.0, 1.0, frames)[:, None, None]
    elbow = sh + np.array([0.0, 0.0, -rig.upper_arms[0]])
    wrist = elbow + rig.forearms[0] * np.array([0.0, -np.cos(0.3), np.sin(0.3)]) * (1 - 0.1 * t)
    pole = elbow + np.array([0.0, 0.3, 0.0])
    head_q = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    return LiftedTake(fps=24.0, rig=rig, shoulder=np.broadcast_to(sh, (frames, 2, 3)).copy(),
                      elbow=np.broadcast_to(elbow, (frames, 2, 3)).copy(), wrist=wrist,
                      elbow_pole=np.broadcast_to(pole, (frames, 2, 3)).copy(), head_rotation=np.zeros((frames, 3)),
                      head_quaternion=head_q, jaw=np.linspace(0.0, 0.3, frames),
                      finger_curl=np.zeros((frames, 2, 5, 3)), eyelids=None, brows=None,
                      arm_depth_sign=np.ones((frames, 2, 2), dtype=np.int8))


class BridgeTest(BlenderTestCase):
    def load(self):
        bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
        obj = bpy.data.objects["SDT_Character"]
        return obj, bridge.resolve_rigmap(obj)

    def test_measure_rig_reads_rest_bone_heads(self):
        obj, rigmap = self.load()
        rig = bridge.measure_rig(obj, rigmap)
        assert abs(rig.upper_arm_left - 0.30) < 1e-4
        assert abs(rig.forearm_right - 0.26) < 1e-4
        assert abs(rig.shoulder_left[0] - 0.175) < 1e-4
        assert rig.head[2] > rig.neck[2]

    def test_a_failing_bake_leaves_the_rig_as_it_was(self):
        obj, rigmap = self.load()
        prior = blender_compat.new_action("user animation", obj)
        blender_compat.assign_action(obj, prior)
        bpy.context.view_layer.objects.active = obj
        bpy.ops.object.mode_set(mode="POSE")
        bpy.context.scene.frame_set(7)
        obj.pose.bones["forearm.L"].location = (0.01, 0.02, 0.0)  # a pose of the user's, outside any action
        obj.pose.bones["forearm.L"].scale = (1.0, 1.1, 1.0)

        def state():
            return (len(bpy.data.objects), sorted(a.name for a in bpy.data.actions),
                    sum(len(pb.constraints) for pb in obj.pose.bones),
                    [tuple(round(v, 6) for row in pb.matrix_basis for v in row) for pb in obj.pose.bones])

        before = state()

        def broken(*_args, **_kwargs):
            raise RuntimeError("bake failed on purpose")

        original, bake_job.BakeJob._reach_check = bake_job.BakeJob._reach_check, broken
        try:
            bridge.apply_lifted(obj, rigmap, _fake_lifted(obj, rigmap), start_frame=1, action_name="take")
        except RuntimeError as exc:
            message = str(exc)
        else:
            message = ""
        finally:
            bake_job.BakeJob._reach_check = original
        assert message == "bake failed on purpose"
        assert state() == before
        assert obj.animation_data.action == prior
        assert obj.mode == "POSE"
        assert bpy.context.scene.frame_current == 7

    def test_apply_keeps_names_unique_and_the_old_action(self):
        obj, rigmap = self.load()
        bpy.data.actions.new("take")  # someone else's action with the wanted name
        first = bridge.apply_lifted(obj, rigmap, _fake_lifted(obj, rigmap), start_frame=1, action_name="take")
        second = bridge.apply_lifted(obj, rigmap, _fake_lifted(obj, rigmap), start_frame=1, action_name="take")
        assert (first.name, second.name) == ("take.001", "take.002")
        assert first.use_fake_user
        assert obj.animation_data.action == second
        assert not any(o.name.startswith(bridge.HELPER_PREFIX) for o in bpy.data.objects)
        assert not any(a.name.startswith(bridge.HELPER_PREFIX) for a in bpy.data.actions)
