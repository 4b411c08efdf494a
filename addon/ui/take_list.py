"""The take list: the armature's take tracks in a UIList, and what an animator does with a take.

Solo (hear and see one take alone), mute, rename (track, strip and action together), delete (the track, its
action, and its sound strip when no other take uses it and the add-on added it), make active action (to edit the
keys: the take's track is muted meanwhile, and the active action before it goes onto an NLA track of its own, so
it keeps playing), and fit the frame range to a take. Each is one undo step. The sound strips follow: a strip is
muted exactly when every take that uses it is silent.
"""

from __future__ import annotations

import bpy

from .. import blender_compat
from ..bake import takes
from . import take_sound
from .properties import get_scene_settings


def panel_armature(context: bpy.types.Context) -> bpy.types.Object | None:
    """The armature the panel works on: the panel's, else the active object when it is an armature."""
    settings = get_scene_settings(context.scene)
    obj = settings.armature or context.view_layer.objects.active
    return obj if obj is not None and obj.type == "ARMATURE" else None


def selected_take(context: bpy.types.Context) -> tuple[bpy.types.Object, takes.Take] | None:
    """The panel armature and the take the list has selected, or None."""
    obj = panel_armature(context)
    index = get_scene_settings(context.scene).take_index
    found = next((t for t in takes.find_takes(obj) if t.index == index), None)
    return (obj, found) if found is not None else None


class SDT_UL_takes(bpy.types.UIList):
    """The armature's NLA tracks that hold takes, newest on top, with solo and mute toggles."""

    def draw_item(self, context: bpy.types.Context, layout: bpy.types.UILayout, _data: object,
                  track: bpy.types.NlaTrack, _icon: int, _active_data: object, _active_prop: str, _index: int = 0,
                  _flt_flag: int = 0) -> None:  # Blender checks the count of these arguments
        obj = panel_armature(context)
        take = takes.take_of(obj, track) if obj is not None else None
        if take is None:
            return
        row = layout.row(align=True)
        row.label(text=track.name, icon="ACTION" if takes.plays(obj, track) else "HIDE_ON")
        op = row.operator("sdt.take_solo", text="", icon="SOLO_ON" if track.is_solo else "SOLO_OFF", emboss=False)
        op.index = take.index
        op = row.operator("sdt.take_mute", text="", emboss=False,
                          icon="CHECKBOX_DEHLT" if track.mute else "CHECKBOX_HLT")
        op.index = take.index

    def filter_items(self, _context: bpy.types.Context, data: object, prop: str) -> tuple[list[int], list[int]]:
        tracks = getattr(data, prop)
        flags = [self.bitflag_filter_item if takes.take_strip(t) is not None else 0 for t in tracks]
        return flags, [len(tracks) - 1 - i for i in range(len(tracks))]  # newest (topmost) first, as in the NLA


class _TakeOperator(bpy.types.Operator):
    """Shared: the take by its NLA track index (the list's selection when -1), and the sound strips after."""

    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012 (Blender reads it as a plain class attribute)
    index: bpy.props.IntProperty(name="Track", default=-1, options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return selected_take(context) is not None

    def _take(self, context: bpy.types.Context) -> tuple[bpy.types.Object, takes.Take] | None:
        if self.index < 0:
            return selected_take(context)
        obj = panel_armature(context)
        found = next((t for t in takes.find_takes(obj) if t.index == self.index), None)
        if found is None:
            return None
        get_scene_settings(context.scene).take_index = self.index
        return obj, found

    def execute(self, context: bpy.types.Context) -> set[str]:
        found = self._take(context)
        if found is None:
            self.report({"ERROR"}, "no take selected")
            return {"CANCELLED"}
        result = self.apply(context, *found)
        take_sound.update_mutes(context.scene)
        for area in context.screen.areas if context.screen else []:
            area.tag_redraw()
        return result

    def apply(self, context: bpy.types.Context, obj: bpy.types.Object, take: takes.Take) -> set[str]:
        raise NotImplementedError


class SDT_OT_take_solo(_TakeOperator):
    """Play this take alone (the other takes and the active action are silent); again: play them all"""

    bl_idname = "sdt.take_solo"
    bl_label = "Solo take"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return panel_armature(context) is not None

    def apply(self, _context: bpy.types.Context, _obj: bpy.types.Object, take: takes.Take) -> set[str]:
        take.track.is_solo = not take.track.is_solo
        return {"FINISHED"}


class SDT_OT_take_mute(_TakeOperator):
    """Mute or unmute this take (its sound strip too, when no other playing take uses it)"""

    bl_idname = "sdt.take_mute"
    bl_label = "Mute take"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return panel_armature(context) is not None

    def apply(self, _context: bpy.types.Context, _obj: bpy.types.Object, take: takes.Take) -> set[str]:
        take.track.mute = not take.track.mute
        return {"FINISHED"}


class SDT_OT_take_rename(_TakeOperator):
    """Rename the take: its NLA track, its strip and its action"""

    bl_idname = "sdt.take_rename"
    bl_label = "Rename take"
    name: bpy.props.StringProperty(name="Name", default="", options={"SKIP_SAVE"})

    def invoke(self, context: bpy.types.Context, _event: object) -> set[str]:
        found = self._take(context)
        if found is None:
            return {"CANCELLED"}
        self.name = found[1].track.name
        return context.window_manager.invoke_props_dialog(self)

    def apply(self, _context: bpy.types.Context, _obj: bpy.types.Object, take: takes.Take) -> set[str]:
        name = self.name.strip()
        if not name:
            self.report({"ERROR"}, "a take needs a name")
            return {"CANCELLED"}
        action = take.strip.action
        if name != action.name and name in bpy.data.actions:
            self.report({"ERROR"}, f"an action named {name!r} exists already: choose another name")
            return {"CANCELLED"}
        action.name = take.strip.name = take.track.name = name
        return {"FINISHED"}


class SDT_OT_take_delete(_TakeOperator):
    """Delete the take: its NLA track, its action, and its sound strip when no other take uses it"""

    bl_idname = "sdt.take_delete"
    bl_label = "Delete take"

    def apply(self, context: bpy.types.Context, obj: bpy.types.Object, take: takes.Take) -> set[str]:
        name, record = take.track.name, take.record
        takes.remove_take(obj, take.track)
        scene = context.scene
        if record.sound_added and record.sound_strip and not take_sound.strip_users(scene, record.sound_strip):
            take_sound.remove_strip(scene, record.sound_strip)
        settings = get_scene_settings(scene)
        remaining = [t.index for t in takes.find_takes(obj)]
        settings.take_index = max([i for i in remaining if i < settings.take_index] + remaining[:1] + [0])
        self.report({"INFO"}, f"deleted take {name!r}")
        return {"FINISHED"}


class SDT_OT_take_make_active(_TakeOperator):
    """Make this take the armature's active action, to edit its keys (its track is muted meanwhile; the active
    action before it goes onto an NLA track of its own and keeps playing)"""

    bl_idname = "sdt.take_make_active"
    bl_label = "Make active action"

    def apply(self, _context: bpy.types.Context, obj: bpy.types.Object, take: takes.Take) -> set[str]:
        anim = obj.animation_data
        action = take.strip.action
        previous = anim.action
        if previous == action:
            self.report({"INFO"}, f"{action.name!r} is the active action already")
            return {"FINISHED"}
        own = next((t for t in takes.find_takes(obj) if t.strip.action == previous), None)
        if own is not None:  # an earlier take made active: it plays from its own track again
            own.track.mute = False
        elif previous is not None:  # the user's action: onto an NLA track of its own, so it keeps playing
            kept = anim.nla_tracks.new()
            kept.name = previous.name
            strip = kept.strips.new(previous.name, round(previous.frame_range[0]), previous)
            blender_compat.strip_action_slot(strip, previous)
        take.track.mute = True
        blender_compat.assign_action(obj, action)
        moved = f"; {previous.name!r} now plays from its own NLA track" if previous is not None and own is None else ""
        self.report({"INFO"}, f"{action.name!r} is the active action (its take track is muted){moved}")
        return {"FINISHED"}


class SDT_OT_take_fit_range(_TakeOperator):
    """Set the scene's frame range to this take's frames"""

    bl_idname = "sdt.take_fit_range"
    bl_label = "Fit frame range to take"

    def apply(self, context: bpy.types.Context, _obj: bpy.types.Object, take: takes.Take) -> set[str]:
        scene = context.scene
        scene.frame_start, scene.frame_end = round(take.strip.frame_start), round(take.strip.frame_end)
        return {"FINISHED"}


def draw_take_list(layout: bpy.types.UILayout, context: bpy.types.Context) -> None:
    """The take list and its buttons (the Takes panel)."""
    obj = panel_armature(context)
    settings = get_scene_settings(context.scene)
    if not takes.find_takes(obj):
        layout.label(text="No takes yet: Generate adds one on its own NLA track", icon="INFO")
        return
    row = layout.row()
    row.template_list("SDT_UL_takes", "", obj.animation_data, "nla_tracks", settings, "take_index", rows=3)
    col = row.column(align=True)
    col.operator("sdt.take_rename", text="", icon="GREASEPENCIL")
    col.operator("sdt.take_make_active", text="", icon="ACTION_TWEAK")
    col.operator("sdt.take_fit_range", text="", icon="PREVIEW_RANGE")
    col.operator("sdt.take_use_style", text="", icon="SOLO_ON")
    col.separator()
    col.operator("sdt.take_delete", text="", icon="X")
    found = selected_take(context)
    if found is not None:  # the selected take's frames, blend and style, under the list
        strip = found[1].strip
        col = layout.column(align=True)
        col.label(text=found[1].track.name, icon="NLA")
        col.label(text=f"Frames {round(strip.frame_start)}-{round(strip.frame_end)}, {strip.blend_type.title()}")


CLASSES = (SDT_UL_takes, SDT_OT_take_solo, SDT_OT_take_mute, SDT_OT_take_rename, SDT_OT_take_delete,
           SDT_OT_take_make_active, SDT_OT_take_fit_range)

__all__ = ["CLASSES", "draw_take_list", "panel_armature", "selected_take"]
