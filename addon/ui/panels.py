"""The sidebar panel (View3D > Sidebar > SDT): audio, armature, rig map, model, take, motion, and Generate."""

from __future__ import annotations

from typing import TYPE_CHECKING

import bpy

from .. import blender_compat
from ..bake import bridge
from ..bake.rig_access import armature_of
from . import run_status, style_browser, styles, take_compare, take_list, take_sound
from .panel_base import GenerateSubPanel, SidebarPanel
from .properties import get_scene_settings

if TYPE_CHECKING:
    from rigs.rigmap import Detection

    from .properties import SDT_SceneSettings

# (armature, bone count, mode, map, file) -> Detection or error text, so drawing stays cheap
_DETECTIONS: dict[tuple[str, int, str, str, str], Detection | str] = {}


def _detection(obj: bpy.types.Object, settings: SDT_SceneSettings) -> Detection | str:
    key = (obj.name, len(obj.data.bones), settings.rigmap_mode, settings.rigmap_builtin, settings.rigmap_file)
    if key not in _DETECTIONS:
        try:
            _DETECTIONS[key] = bridge.resolve_rigmap(obj, settings.rigmap_mode, settings.rigmap_builtin,
                                                     settings.rigmap_file)
        except Exception as exc:  # shown in the panel; the operator reports the same error when run
            _DETECTIONS[key] = str(exc)
        if len(_DETECTIONS) > 64:
            _DETECTIONS.pop(next(iter(_DETECTIONS)))
    return _DETECTIONS[key]


class SDT_PT_generate(SidebarPanel, bpy.types.Panel):
    bl_label = "Gestures from audio"
    bl_idname = "SDT_PT_generate"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True  # labels in their own column: readable at the sidebar's default width
        layout.use_property_decorate = False
        settings = get_scene_settings(context.scene)
        col = layout.column()
        row = col.row()
        row.use_property_split = False  # an expanded enum reads best across the whole width
        row.prop(settings, "audio_source", expand=True)
        if settings.audio_source == "FILE":
            col.prop(settings, "audio_path")
        elif context.scene.sequence_editor is not None:
            col.prop_search(settings, "sound_strip", context.scene.sequence_editor,
                            "strips" if hasattr(context.scene.sequence_editor, "strips") else "sequences")
        else:
            col.label(text="The sequencer has no strips", icon="INFO")
        col.prop(settings, "armature")
        col.prop(settings, "model_path")
        box = layout.box()
        row = box.row()
        row.use_property_split = False
        row.prop(settings, "take_mode", expand=True)
        row = box.row(align=True)
        row.prop(settings, "seed" if settings.take_mode == "RANDOM" else "template_index")
        row.operator("sdt.new_seed", text="", icon="RNDCURVE")  # the dice: a new seed, or a new row
        if settings.take_mode == "RANDOM":
            row = box.row(align=True)
            row.prop(settings, "style_drift")
            sub = row.row(align=True)
            sub.active = settings.style_drift
            sub.prop(settings, "drift_hold")
        if settings.take_mode == "BLEND":
            box.prop(settings, "template_b")
            box.prop(settings, "blend", slider=True)
        if settings.take_mode != "RANDOM":
            styles.draw_rows(box, context)
        col = layout.column()
        col.prop(settings, "strength", text="Strength")
        col.prop(settings, "smoothing", slider=True)
        col.prop(settings, "arm_mode")
        if settings.audio_source == "FILE":
            col.prop(settings, "start_frame")
        else:
            strip = _source_strip(context.scene, settings.sound_strip)
            if strip is not None:
                col.label(text=f"Starts at frame {take_sound.strip_start(context.scene, strip)}, with the strip",
                          icon="SEQUENCE")
        col.prop(settings, "action_name", text="Take name")
        row = col.row()
        row.prop(settings, "layer_blend", expand=True)
        sub = col.column(align=True)
        sub.use_property_split = False  # the checkboxes' own labels, across the whole width
        sub.prop(settings, "fit_frame_range", text="Fit frame range to take")
        sub.prop(settings, "sync_audio", text="Sync playback to audio")
        _draw_playback(sub, context.scene, settings)
        if not run_status.draw(layout, context):  # a run in progress: its progress bar and Cancel instead
            layout.operator("sdt.generate_gestures", icon="PLAY_SOUND")
        layout.operator("sdt.preview_2d", icon="FILE_MOVIE")  # the current take as a video (2-D preview panel)
        layout.operator("sdt.export_usd", icon="EXPORT")
        layout.operator("sdt.open_manual", icon="HELP")  # docs/addon.md


def _source_strip(scene: bpy.types.Scene, name: str):
    return next((s for s in take_sound.sound_strips(scene) if s.name == name), None)


def _draw_playback(layout: bpy.types.UILayout, scene: bpy.types.Scene, settings: SDT_SceneSettings) -> None:
    """Says how playback keeps to the speech: Sync to Audio with scrubbing, or what is off."""
    if take_sound.playback_synced(scene):
        layout.label(text="Audio sync and scrub on", icon="CHECKMARK")
    elif settings.sync_audio:
        layout.label(text="Audio sync: on at next take", icon="INFO")
    else:
        layout.label(text="No audio sync: may drift", icon="ERROR")


class SDT_PT_controls(GenerateSubPanel, bpy.types.Panel):
    """Strength per body part, offsets and the behaviour in silence (docs/addon.md, "Controls")."""

    bl_label = "Controls"
    bl_idname = "SDT_PT_controls"
    bl_options = {"DEFAULT_CLOSED"}  # noqa: RUF012 (Blender reads it as a plain class attribute)

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = get_scene_settings(context.scene)
        col = layout.column(align=True)
        col.label(text="Strength per part")
        for name in ("arms_strength", "hands_strength", "head_strength", "face_strength"):
            col.prop(settings, name, slider=True)
        col = layout.column(align=True)
        col.label(text="Offsets")
        col.prop(settings, "hand_height", text="Hands up", slider=True)
        col.prop(settings, "hand_spread", text="Hands out", slider=True)
        col.prop(settings, "head_pitch")
        layout.prop(settings, "silence")
        col = layout.column(align=True)
        col.prop(settings, "reduce_keys")
        sub = col.column(align=True)
        sub.active = settings.reduce_keys
        sub.prop(settings, "reduce_rotation", text="Degrees")
        sub.prop(settings, "reduce_location", text="Of a bone")
        _draw_regenerate(layout.box(), context, settings)


def _draw_regenerate(layout: bpy.types.UILayout, context: bpy.types.Context, settings: SDT_SceneSettings) -> None:
    """Regenerate a frame range of the take selected in the take list, with the panel's take settings."""
    layout.label(text="Regenerate a range", icon="FILE_REFRESH")
    col = layout.column(align=True)
    col.prop(settings, "regen_first", text="From")
    col.prop(settings, "regen_last", text="To")
    col.prop(settings, "regen_crossfade")
    selected = take_list.selected_take(context)
    if selected is None:
        layout.label(text="Select a take in the take list", icon="INFO")
        return
    obj, take = selected
    layout.label(text=f"of {take.track.name}")
    row = layout.row()
    row.enabled = run_status.current() is None
    row.operator_context = "INVOKE_DEFAULT"
    op = row.operator("sdt.generate_gestures", text="Regenerate range")
    op.armature, op.regenerate = obj.name, take.track.name
    op.range_first, op.range_last, op.crossfade = settings.regen_first, settings.regen_last, settings.regen_crossfade


class SDT_PT_takes(GenerateSubPanel, bpy.types.Panel):
    bl_label = "Takes"
    bl_idname = "SDT_PT_takes"

    def draw(self, context: bpy.types.Context) -> None:
        take_list.draw_take_list(self.layout, context)
        take_compare.draw_compare(self.layout, context)


class SDT_PT_styles(GenerateSubPanel, bpy.types.Panel):
    bl_label = "Favourite styles"
    bl_idname = "SDT_PT_styles"

    def draw(self, context: bpy.types.Context) -> None:
        styles.draw_favourites(self.layout, context)


class SDT_PT_style_browser(GenerateSubPanel, bpy.types.Panel):
    bl_label = "Style browser"
    bl_idname = "SDT_PT_style_browser"

    def draw(self, context: bpy.types.Context) -> None:
        style_browser.draw_browser(self.layout, context)


class SDT_PT_rig(GenerateSubPanel, bpy.types.Panel):
    bl_label = "Rig map"
    bl_idname = "SDT_PT_rig"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = get_scene_settings(context.scene)
        layout.prop(settings, "rigmap_mode")
        if settings.rigmap_mode == "BUILTIN":
            layout.prop(settings, "rigmap_builtin")
        elif settings.rigmap_mode == "FILE":
            layout.prop(settings, "rigmap_file")
        obj = armature_of(settings.armature or context.view_layer.objects.active)
        if obj is None:
            layout.label(text="Select an armature (or its mesh)", icon="ERROR")
            return
        detection = _detection(obj, settings)
        if isinstance(detection, str):
            layout.label(text=detection, icon="ERROR")
            return
        layout.label(text=f"Map: {detection.name}  ({len(detection.mapped)} roles mapped)",
                     icon="CHECKMARK" if detection.ok else "ERROR")
        if detection.missing_required:
            layout.label(text="Required, missing: " + ", ".join(detection.missing_required), icon="ERROR")
        if detection.missing:
            col = layout.column(align=True)
            col.label(text="Not mapped (not driven):")
            for i in range(0, len(detection.missing), 4):
                col.label(text="  " + ", ".join(detection.missing[i:i + 4]))


__all__ = ["SDT_PT_controls", "SDT_PT_generate", "SDT_PT_rig", "SDT_PT_style_browser", "SDT_PT_styles", "SDT_PT_takes",
           "blender_compat"]
