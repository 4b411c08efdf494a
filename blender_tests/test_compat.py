"""addon/blender_compat.py: the same action, F-curve and sequencer calls work in Blender 3.4 and 5.0."""

from __future__ import annotations

import bpy
from helpers import REPO, BlenderTestCase

from addon import blender_compat


def _armature() -> bpy.types.Object:
    arm = bpy.data.armatures.new("Rig")
    obj = bpy.data.objects.new("Rig", arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    bone = arm.edit_bones.new("bone")
    bone.head, bone.tail = (0, 0, 0), (0, 0, 1)
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


class CompatTest(BlenderTestCase):
    def test_keyed_action_drives_the_pose(self):
        """An action made with new_action/new_fcurve, bulk-keyed and assigned, moves the bone at each frame."""
        obj = _armature()
        action = blender_compat.new_action("take", obj)
        curve = blender_compat.new_fcurve(action, 'pose.bones["bone"].location', 2, "bone")
        curve.keyframe_points.add(3)
        curve.keyframe_points.foreach_set("co", [1, 0.0, 2, 0.5, 3, 1.0])
        curve.update()
        blender_compat.assign_action(obj, action)
        blender_compat.assign_action(obj, action)  # assigning twice is safe
        assert [c.data_path for c in blender_compat.fcurves(action)] == ['pose.bones["bone"].location']
        bpy.context.scene.frame_set(2)
        assert abs(obj.pose.bones["bone"].location[2] - 0.5) < 1e-6
        bpy.context.scene.frame_set(3)
        assert abs(obj.pose.bones["bone"].location[2] - 1.0) < 1e-6

    def test_sound_strip_lands_in_the_sequencer(self):
        """A sound strip added through sequencer_strips sits at the requested frame with the file's path."""
        scene = bpy.context.scene
        strips = blender_compat.sequencer_strips(scene)
        wav = REPO / "sdt_core" / "data" / "demo_speech.wav"
        strip = strips.new_sound("speech", str(wav), 1, 10)
        assert strip.frame_start == 10
        assert len(blender_compat.sequencer_strips(scene)) == 1
        assert blender_compat.progress_scale() > 0
