"""Takes on the NLA, on the default character with a user's leg animation, through the add-on's own operator.

Each take goes onto its own NLA track over the user's action (which stays active, so its leg key keeps playing),
keys only the mapped upper-body bones, and plays its speech from one sound strip: a second take of the same
speech reuses it, a take of a strip starts at the strip. The take list's operations (solo, mute, rename, make
active, fit range, delete) are run on real takes. The model is the reference checkpoint with random weights, as in
test_addon.
"""

from __future__ import annotations

import shutil
import tempfile
import unittest
from pathlib import Path

import bpy
import numpy as np
from test_addon import ARMATURE, AUDIO, MODEL, START, AddonTestCase
from test_style_browser import temporary_cache

from addon import blender_compat
from addon.bake import takes
from addon.ui import styles, take_sound

LEG = "thigh.L"
ROW = 3526  # a row of the default model's table beyond the old cap of 1023


def _leg_action(obj: bpy.types.Object) -> tuple[bpy.types.Action, str, int]:
    """The user's animation: one leg bone keyed from frame 1 to 100 (a rotation the take never touches)."""
    action = blender_compat.new_action("walk", obj)
    pbone = obj.pose.bones[LEG]
    path, index = ((f'pose.bones["{LEG}"].rotation_quaternion', 1) if pbone.rotation_mode == "QUATERNION"
                   else (f'pose.bones["{LEG}"].rotation_euler', 0))
    curve = blender_compat.new_fcurve(action, path, index, LEG)
    curve.keyframe_points.insert(1, 0.0)
    curve.keyframe_points.insert(100, 0.6)
    blender_compat.assign_action(obj, action)
    return action, path, index


def _take_tracks(obj) -> list:
    return [t.track for t in takes.find_takes(obj)]


def _sound_strips() -> list:
    return take_sound.sound_strips(bpy.context.scene)


class TakeLayerTest(AddonTestCase):
    def test_takes_layer_over_the_users_action_and_share_one_sound_strip(self):
        obj = self.load_character()
        walk, path, index = _leg_action(obj)
        assert self.generate(take_mode="TEMPLATE", template_index=0) == {"FINISHED"}
        assert obj.animation_data.action is walk  # never replaced
        assert not walk.use_fake_user
        tracks = _take_tracks(obj)
        assert [t.name for t in tracks] == ["arctic_a0007 row 0"], [t.name for t in tracks]
        strip = takes.take_strip(tracks[0])
        assert len(tracks[0].strips) == 1
        assert round(strip.frame_start) == START, strip.frame_start
        assert strip.blend_type == "REPLACE"
        assert strip.extrapolation == "NOTHING"
        take = strip.action
        record = takes.TakeRecord.of(take)
        assert record.start_frame == START, record
        assert record.sound_added, record
        assert record.template.get("spec") == "row:0", record
        # only upper-body bones are keyed; no leg channel
        bones = {c.data_path.split('"')[1] for c in blender_compat.fcurves(take) if c.data_path.startswith("pose.")}
        assert not bones & {LEG, "thigh.R", "shin.L", "shin.R", "foot.L", "foot.R"}, bones
        assert {"upper_arm.R", "forearm.L", "head"} <= bones, bones
        # the leg key keeps playing under the take; the arms move with the take
        leg_curve = next(c for c in blender_compat.fcurves(walk) if c.data_path == path)
        hands = []
        for frame in range(START, START + record.frames, 7):
            bpy.context.scene.frame_set(frame)
            value = obj.pose.bones[LEG].path_resolve(path.split(".")[-1])[index]
            assert abs(value - leg_curve.evaluate(frame)) < 1e-5, (frame, value, leg_curve.evaluate(frame))
            hands.append(np.array(obj.pose.bones["hand.R"].head))
        assert np.ptp(np.array(hands), axis=0).max() > 0.01  # the right hand travels over the take
        sounds = _sound_strips()
        assert len(sounds) == 1
        assert round(take_sound.strip_start(bpy.context.scene, sounds[0])) == START
        scene = bpy.context.scene
        assert scene.sync_mode == "AUDIO_SYNC"
        assert scene.use_audio_scrub
        # a second take of the same speech: its own track on top, Combine, the same sound strip, range fitted
        assert self.generate(template_index=1, layer_blend="COMBINE", fit_frame_range=True) == {"FINISHED"}
        tracks = _take_tracks(obj)
        assert [t.name for t in tracks] == ["arctic_a0007 row 0", "arctic_a0007 row 1"]
        second = takes.take_strip(tracks[1])
        assert second.blend_type == "COMBINE"
        assert round(second.frame_start) == START
        assert [s.name for s in _sound_strips()] == [sounds[0].name]  # reused, not added
        assert takes.TakeRecord.of(second.action).sound_strip == sounds[0].name
        assert (scene.frame_start, scene.frame_end) == (START, START + record.frames - 1)
        assert obj.animation_data.action is walk

    def test_an_active_action_on_the_arms_is_pushed_down_below_the_take(self):
        """A rig's own clip on the arm bones (a glTF's animation) would play over the take: Generate pushes it down
        onto its own track below the take's, where it is kept and still plays the legs; the arms follow the take.
        (Undo needs a window: ui_driver's user action keys an arm too, and one ed.undo brings it back.)"""
        obj = self.load_character()
        clip, leg_path, leg_index = _leg_action(obj)
        clip.name = "clip"
        arm = "upper_arm.R"
        pbone = obj.pose.bones[arm]
        arm_path = (f'pose.bones["{arm}"].rotation_quaternion' if pbone.rotation_mode == "QUATERNION"
                    else f'pose.bones["{arm}"].rotation_euler')
        curve = blender_compat.new_fcurve(clip, arm_path, 1, arm)  # the arm swung far from any take's pose
        curve.keyframe_points.insert(1, 0.9)
        curve.keyframe_points.insert(100, -0.9)
        assert self.generate(take_mode="TEMPLATE", template_index=0) == {"FINISHED"}
        anim = obj.animation_data
        (take,) = takes.find_takes(obj)
        record = take.record
        below = anim.nla_tracks[take.index - 1]
        assert anim.action is None, anim.action
        assert record.pushed_down == below.name == "clip", (record, below.name)
        assert [s.action for s in below.strips] == [clip]
        assert not below.mute
        assert clip.users >= 1
        assert not clip.use_fake_user
        take_curves = {(c.data_path, c.array_index): c for c in blender_compat.fcurves(take.strip.action)}
        leg_curve = next(c for c in blender_compat.fcurves(clip) if c.data_path == leg_path)
        for frame in range(START, START + record.frames, 9):
            bpy.context.scene.frame_set(frame)
            got = getattr(pbone, arm_path.rsplit(".", 1)[1])
            for i in range(len(got)):  # the arm is the take's
                assert abs(got[i] - take_curves[(arm_path, i)].evaluate(frame)) < 1e-5, (frame, i)
            leg = obj.pose.bones[LEG].path_resolve(leg_path.rsplit(".", 1)[1])[leg_index]
            assert abs(leg - leg_curve.evaluate(frame)) < 1e-5, (frame, leg)  # the clip still plays the legs

    def test_a_strip_source_starts_the_keys_at_the_strip_and_a_row_beyond_1023_is_reachable(self):
        """A take of a strip at frame 60 keys from 60 on and adds no strip; the default model's row 3526 (of more
        than 1023, the old cap) is taken as asked."""
        obj = self.load_character()
        scene = bpy.context.scene
        strip = blender_compat.sequencer_strips(scene).new_sound("speech", str(AUDIO), 1, 60)
        scene.sdt.audio_source = "STRIP"
        scene.sdt.sound_strip = strip.name
        scene.sdt.model_path = ""  # the shipped default model: a table of thousands of rows
        rows = styles.template_rows(styles.model_file(bpy.context))
        assert isinstance(rows, int), rows
        assert rows > ROW > 1023, rows
        assert self.generate(take_mode="TEMPLATE", template_index=ROW, start_frame=1) == {"FINISHED"}
        take = takes.take_strip(_take_tracks(obj)[0])
        assert round(take.frame_start) == 60, take.frame_start
        first = min(c.keyframe_points[0].co[0] for c in blender_compat.fcurves(take.action))
        assert round(first) == 60, first
        assert [s.name for s in _sound_strips()] == [strip.name]  # the strip is used, none added
        record = takes.TakeRecord.of(take.action)
        assert record.sound_strip == strip.name
        assert not record.sound_added
        assert record.template["spec"] == f"row:{ROW}", record.template
        assert take.action.name == f"arctic_a0007 row {ROW}", take.action.name
        assert obj.animation_data.action is None  # nothing was active: nothing is


class StyleTest(AddonTestCase):
    def test_dice_favourites_and_a_takes_style(self):
        """The dice draws a new seed or a row in range; favourites keep rows and survive saving the .blend; a
        take's row goes back into the panel."""
        obj = self.load_character()
        temporary_cache(self)  # no style table: a favourite is named by its row
        settings = bpy.context.scene.sdt
        settings.model_path = ""
        rows = styles.template_rows(styles.model_file(bpy.context))
        settings.take_mode, settings.seed = "RANDOM", 5
        seeds = set()
        for _ in range(3):
            assert bpy.ops.sdt.new_seed() == {"FINISHED"}
            seeds.add(settings.seed)
        assert len(seeds) > 1, seeds  # three draws of 2**31 seeds
        settings.take_mode = "TEMPLATE"
        drawn = set()
        for _ in range(3):
            assert bpy.ops.sdt.new_seed() == {"FINISHED"}
            assert 0 <= settings.template_index < rows, settings.template_index
            drawn.add(settings.template_index)
        assert len(drawn) > 1, drawn
        settings.template_index = ROW
        assert bpy.ops.sdt.style_add() == {"FINISHED"}
        assert [(f.name, f.row) for f in settings.favourites] == [(f"row {ROW}", ROW)]
        settings.favourites[0].name = "big hands"
        saved = Path(tempfile.mkdtemp(prefix="sdt_styles_")) / "styles.blend"
        self.addCleanup(shutil.rmtree, saved.parent, True)
        bpy.ops.wm.save_as_mainfile(filepath=str(saved), copy=True)
        bpy.ops.wm.open_mainfile(filepath=str(saved))
        settings = bpy.context.scene.sdt
        assert [(f.name, f.row) for f in settings.favourites] == [("big hands", ROW)]
        settings.template_index = 0
        assert bpy.ops.sdt.style_use() == {"FINISHED"}
        assert (settings.take_mode, settings.template_index) == ("TEMPLATE", ROW)
        assert bpy.ops.sdt.style_remove() == {"FINISHED"}
        assert len(settings.favourites) == 0
        # a random take's row, back into the panel
        obj = bpy.data.objects[ARMATURE]  # the reloaded file's
        settings.model_path = str(MODEL)
        settings.armature = obj
        assert self.generate(take_mode="RANDOM", seed=7, style_drift=False) == {"FINISHED"}
        (take,) = takes.find_takes(obj)
        settings.take_index = take.index
        drew = take.record.template["row"]
        assert bpy.ops.sdt.take_use_style() == {"FINISHED"}
        assert (settings.take_mode, settings.template_index) == ("TEMPLATE", drew)
        assert take.track.name.endswith(f"row {drew} seed 7"), take.track.name
        # a shifting style's seed and hold, back into the panel
        # (a hold other than the default 2 s, so that the take's name carries it; short, so that the 4 s speech
        # holds a change of row)
        assert self.generate(take_mode="RANDOM", seed=9, style_drift=True, drift_hold=1.5) == {"FINISHED"}
        drifting = takes.find_takes(obj)[-1]
        assert drifting.track.name.endswith("drift 1.5 seed 9"), drifting.track.name
        settings.take_index, settings.seed, settings.drift_hold = drifting.index, 1, 3.0
        assert bpy.ops.sdt.take_use_style() == {"FINISHED"}
        assert (settings.take_mode, settings.style_drift, settings.seed, settings.drift_hold) == ("RANDOM", True, 9,
                                                                                                   1.5)
        # a shifting style's favourite: the row it shows at the current frame, before and after its first change
        record = drifting.record
        fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
        first_change = record.start_frame + record.template["changes_s"][0] * fps
        for frame, row in ((record.start_frame, record.template["rows"][0]),
                           (int(first_change) + 2, record.template["rows"][1])):
            bpy.context.scene.frame_set(frame)
            assert bpy.ops.sdt.style_add() == {"FINISHED"}
            assert settings.favourites[-1].row == row, (frame, row, settings.favourites[-1].row)


class TakeListTest(AddonTestCase):
    def _select(self, obj, track) -> None:
        bpy.context.scene.sdt.take_index = list(obj.animation_data.nla_tracks).index(track)

    def test_the_take_lists_operations(self):
        obj = self.load_character()
        walk, _, _ = _leg_action(obj)
        bpy.context.scene.sdt.armature = obj
        assert self.generate(take_mode="TEMPLATE", template_index=0) == {"FINISHED"}
        (track,) = _take_tracks(obj)
        sound = _sound_strips()[0]
        self._select(obj, track)
        assert bpy.ops.sdt.take_mute() == {"FINISHED"}
        assert track.mute
        assert sound.mute
        assert bpy.ops.sdt.take_mute() == {"FINISHED"}
        assert not track.mute
        assert not sound.mute
        assert bpy.ops.sdt.take_solo() == {"FINISHED"}
        assert track.is_solo
        assert bpy.ops.sdt.take_solo() == {"FINISHED"}
        assert not track.is_solo
        assert bpy.ops.sdt.take_rename(name="hello take") == {"FINISHED"}
        strip = takes.take_strip(track)
        assert track.name == strip.name == strip.action.name == "hello take"
        bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, 250
        assert bpy.ops.sdt.take_fit_range() == {"FINISHED"}
        assert (bpy.context.scene.frame_start, bpy.context.scene.frame_end) == (
            round(strip.frame_start), round(strip.frame_end))
        assert bpy.ops.sdt.take_make_active() == {"FINISHED"}
        assert obj.animation_data.action is strip.action
        assert track.mute
        kept = [t for t in obj.animation_data.nla_tracks if t.strips and t.strips[0].action is walk]
        assert len(kept) == 1
        assert not kept[0].mute
        assert not sound.mute  # the take's track is muted, but its keys play as the active action
        take_name = strip.action.name
        assert bpy.ops.sdt.take_delete() == {"FINISHED"}
        assert not _take_tracks(obj)
        assert take_name not in bpy.data.actions
        assert not _sound_strips()  # the add-on's strip, used by no other take
        assert "walk" in bpy.data.actions
        assert obj.animation_data.action is None


if __name__ == "__main__":
    unittest.main()
