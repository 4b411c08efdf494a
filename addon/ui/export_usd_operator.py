"""``SDT_OT_export_usd`` (``sdt.export_usd``): the animated character to a USD file (``export.py``)."""

from __future__ import annotations

from typing import Any

import bpy
from bpy_extras.io_utils import ExportHelper

from .. import blender_compat
from ..usd import export
from .preferences import get_preferences


def _writer_items(_self: Any, _context: Any) -> list[tuple[str, str, str]]:
    items = [("SDT", "SDT writer", "UsdSkel written with usd-core: skinned meshes, skeleton, animation and the "
                                   "speech audio; works in every supported Blender")]
    if export.blender_exporter_available():
        items.append(("BLENDER", "Blender's exporter", "Blender's own USD exporter (armatures from 4.1 on)"))
    _ITEMS[:] = items
    return _ITEMS


_ITEMS: list[tuple[str, str, str]] = []


class SDT_OT_export_usd(bpy.types.Operator, ExportHelper):
    """Export the armature, its skinned meshes, its animation and the speech audio to USD"""

    bl_idname = "sdt.export_usd"
    bl_label = "Export USD"
    bl_options = {"REGISTER"}  # noqa: RUF012 (writes a file; the scene is unchanged, so no undo step)

    filename_ext = ".usd"
    filter_glob: bpy.props.StringProperty(default="*.usd;*.usda;*.usdc", options={"HIDDEN"})
    writer: bpy.props.EnumProperty(name="Writer", items=_writer_items,
                                   description="Which USD writer to use")
    armature: bpy.props.StringProperty(
        name="Armature", default="", options={"HIDDEN", "SKIP_SAVE"},
        description="Name of the armature object; empty: the panel's armature, then the active object")
    use_scene_range: bpy.props.BoolProperty(
        name="Scene frame range", default=False,
        description="Export the scene's frame range instead of the active action's")
    include_audio: bpy.props.BoolProperty(
        name="Audio", default=True,
        description="Reference the sequencer's sound strip (SDT writer: UsdMedia.SpatialAudio)")
    copy_audio: bpy.props.BoolProperty(
        name="Copy audio", default=False,
        description="Copy the sound file beside the USD file and reference the copy, so they travel together")

    def _armature(self, context: bpy.types.Context) -> bpy.types.Object | None:
        if self.armature:
            return bpy.data.objects.get(self.armature)
        settings = getattr(context.scene, "sdt", None)
        return (settings.armature if settings is not None else None) or context.view_layer.objects.active

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = self._armature(context)
        scene = context.scene
        frame_range = (scene.frame_start, scene.frame_end) if self.use_scene_range else None
        prefs = get_preferences(context)
        wm = context.window_manager
        scale = blender_compat.progress_scale()
        wm.progress_begin(0, scale)
        try:
            result = export.export_usd(
                obj, self.filepath, writer=self.writer or "SDT", frame_range=frame_range,
                include_audio=self.include_audio, copy_audio=self.copy_audio,
                python=prefs.core_python if prefs else "",
                progress=lambda done, total: wm.progress_update(int(done / total * (scale - 1))))
        except export.UsdExportError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        self.report({"INFO"}, f"wrote {result.path} (frames {result.frame_start}-{result.frame_end})")
        return {"FINISHED"}
