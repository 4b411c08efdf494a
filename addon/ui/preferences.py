"""Add-on preferences: where the core's Python and the default model are (both optional)."""

from __future__ import annotations

import bpy

ADDON_PACKAGE = __package__.rpartition(".")[0]  # the add-on's package: this module sits in its ui/


class SDT_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_PACKAGE

    core_python: bpy.props.StringProperty(
        name="Core Python", subtype="FILE_PATH", default="",
        description="Python that can import sdt_core and torch (the project's .venv/bin/python); empty: "
                    "$SDT_PYTHON, then the .venv beside the add-on, then python3 on PATH")
    default_model: bpy.props.StringProperty(
        name="Default model", subtype="FILE_PATH", default="",
        description="Model file (.safetensors) used when the scene names none; empty: the core's default model")

    def draw(self, _context: bpy.types.Context) -> None:
        layout = self.layout
        layout.prop(self, "core_python")
        layout.prop(self, "default_model")


def get_preferences(context: bpy.types.Context | None = None) -> SDT_AddonPreferences | None:
    """The preferences, or None when the add-on was registered without being enabled (tests, scripts)."""
    context = context or bpy.context
    addon = context.preferences.addons.get(ADDON_PACKAGE)
    return addon.ui.preferences if addon is not None else None
