"""Styles you can find again: every template row of the model, a dice for a new take, and favourites.

The Template field reaches every row of the model's table (its size is read from the model file's header, no
weights loaded); the dice draws a new seed (Random) or a new row (Template); "use this take's style" puts the row a
take was made with back into the panel, so a random take on row 3526 can be made again; favourites keep rows under
names of the user's in the .blend.
"""

from __future__ import annotations

import random
from pathlib import Path

import bpy

from ..bake import takes
from ..core_link.core_path import ensure_importable
from .preferences import get_preferences
from .properties import get_scene_settings
from .take_list import selected_take

_ROWS: dict[tuple[str, float], int | str] = {}  # (model file, mtime) -> row count, or why it is unknown


def model_file(context: bpy.types.Context) -> Path | None:
    """The model the next take uses: the panel's, the preference's, else the shipped default (None if none)."""
    settings = get_scene_settings(context.scene)
    prefs = get_preferences(context)
    path = settings.model_path or (prefs.default_model if prefs else "")
    if path:
        return Path(bpy.path.abspath(path))
    ensure_importable()
    from sdt_core.data import DEFAULT_MODEL

    return DEFAULT_MODEL if DEFAULT_MODEL.is_file() else None


def template_rows(path: Path | None) -> int | str:
    """The number of rows of the model's template table, or a short reason why it is not known."""
    if path is None:
        return "no model"
    try:
        key = (str(path), path.stat().st_mtime)
    except OSError:
        return f"model not found: {path.name}"
    if key not in _ROWS:
        ensure_importable()
        from sdt_core.errors import SdtError
        from sdt_core.numpy_engine.model_file import open_model_file

        try:
            _ROWS[key] = int(open_model_file(path).config.num_templates)
        except SdtError as exc:
            _ROWS[key] = str(exc)
    return _ROWS[key]


def take_row(record: takes.TakeRecord) -> int | None:
    """The template row a take was made with, or None (a blend, a vector)."""
    return record.row


class SDT_OT_new_seed(bpy.types.Operator):
    """Roll the dice: a new random seed (Random takes) or a new random row of the model's table (Template)"""

    bl_idname = "sdt.new_seed"
    bl_label = "New seed"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012 (Blender reads it as a plain class attribute)

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = get_scene_settings(context.scene)
        if settings.take_mode == "RANDOM":
            settings.seed = random.randrange(2**31 - 1)
            return {"FINISHED"}
        rows = template_rows(model_file(context))
        if isinstance(rows, str):
            self.report({"ERROR"}, f"cannot draw a row: {rows}")
            return {"CANCELLED"}
        settings.template_index = random.randrange(rows)
        return {"FINISHED"}


class SDT_OT_take_use_style(bpy.types.Operator):
    """Use the selected take's style again: its template row goes into the panel (Template mode), or a shifting
    style's seed and hold (Random mode)"""

    bl_idname = "sdt.take_use_style"
    bl_label = "Use this take's style"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return selected_take(context) is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        found = selected_take(context)
        settings = get_scene_settings(context.scene)
        template = found[1].record.template if found is not None else {}
        if str(template.get("spec", "")).partition(":")[0] == "drift" and isinstance(template.get("seed"), int):
            # a shifting style: its seed and hold replay it (the same rows at the same times)
            settings.take_mode, settings.style_drift, settings.seed = "RANDOM", True, template["seed"]
            settings.drift_hold = float(template.get("hold_s", settings.drift_hold))
            self.report({"INFO"}, f"shifting style of seed {template['seed']}, every {settings.drift_hold:g} s")
            return {"FINISHED"}
        row = take_row(found[1].record) if found is not None else None
        if row is None:
            self.report({"ERROR"}, "this take was not made from one template row")
            return {"CANCELLED"}
        settings.take_mode, settings.template_index = "TEMPLATE", row
        self.report({"INFO"}, f"template row {row}")
        return {"FINISHED"}


class SDT_OT_style_add(bpy.types.Operator):
    """Keep a style as a favourite: the panel's template row, or in Random mode the selected take's row (a shifting
    style's row at the current frame)"""

    bl_idname = "sdt.style_add"
    bl_label = "Add favourite style"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012
    row: bpy.props.IntProperty(name="Row", default=-1, options={"HIDDEN", "SKIP_SAVE"},
                               description="The row to keep (-1: the panel's, or the selected take's)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        from .style_browser import style_name  # the browser imports this module

        settings = get_scene_settings(context.scene)
        row: int | None = self.row if self.row >= 0 else None
        if row is None and settings.take_mode == "TEMPLATE":
            row = settings.template_index
        note = ""
        if row is None:
            found = selected_take(context)
            record = found[1].record if found is not None else None
            if record is not None and "changes_s" in record.template:  # a shifting style: the row shown now
                scene = context.scene
                frame = scene.frame_current
                row = record.row_at(frame, scene.render.fps / scene.render.fps_base)
                note = f" (the shifting style's row at frame {frame})"
            elif record is not None:
                row = take_row(record)
        if row is None:
            self.report({"ERROR"}, "choose a template row, or select a take made from one")
            return {"CANCELLED"}
        favourite = settings.favourites.add()
        name = style_name(context, row)
        favourite.row, favourite.name = row, f"{row}: {name}" if name else f"row {row}"
        self.report({"INFO"}, f"favourite {favourite.name!r}{note}")
        settings.favourite_index = len(settings.favourites) - 1
        return {"FINISHED"}


class SDT_OT_style_remove(bpy.types.Operator):
    """Remove the selected favourite style"""

    bl_idname = "sdt.style_remove"
    bl_label = "Remove favourite style"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        settings = get_scene_settings(context.scene)
        return 0 <= settings.favourite_index < len(settings.favourites)

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = get_scene_settings(context.scene)
        settings.favourites.remove(settings.favourite_index)
        settings.favourite_index = max(0, min(settings.favourite_index, len(settings.favourites) - 1))
        return {"FINISHED"}


class SDT_OT_style_use(bpy.types.Operator):
    """Use the selected favourite style for the next take (Template mode, its row)"""

    bl_idname = "sdt.style_use"
    bl_label = "Use favourite style"
    bl_options = {"REGISTER", "UNDO"}  # noqa: RUF012

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return SDT_OT_style_remove.poll(context)

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = get_scene_settings(context.scene)
        favourite = settings.favourites[settings.favourite_index]
        settings.take_mode, settings.template_index = "TEMPLATE", favourite.row
        return {"FINISHED"}


class SDT_UL_styles(bpy.types.UIList):
    """Favourite styles: the name (editable in place) and the row."""

    def draw_item(self, _context: bpy.types.Context, layout: bpy.types.UILayout, _data: object,
                  item: bpy.types.PropertyGroup, _icon: int, _active_data: object, _active_prop: str,
                  _index: int = 0, _flt_flag: int = 0) -> None:  # Blender checks the count of these arguments
        row = layout.row(align=True)
        row.prop(item, "name", text="", emboss=False, icon="SOLO_ON")
        if not item.name.startswith(f"{item.row}:"):  # renamed by the user: the row still shows
            row.label(text=f"row {item.row}")


def draw_rows(layout: bpy.types.UILayout, context: bpy.types.Context) -> None:
    """The template row's range under the Template field, or why the row cannot be used."""
    settings = get_scene_settings(context.scene)
    rows = template_rows(model_file(context))
    if isinstance(rows, str):
        layout.label(text=f"Rows unknown: {rows}", icon="INFO")
        return
    rows_used = [settings.template_index] + ([settings.template_b] if settings.take_mode == "BLEND" else [])
    if any(r >= rows for r in rows_used):
        layout.label(text=f"Out of range: rows 0..{rows - 1}", icon="ERROR")
    else:
        layout.label(text=f"Rows 0..{rows - 1} in this model")


def draw_favourites(layout: bpy.types.UILayout, context: bpy.types.Context) -> None:
    settings = get_scene_settings(context.scene)
    row = layout.row()
    row.template_list("SDT_UL_styles", "", settings, "favourites", settings, "favourite_index", rows=2)
    col = row.column(align=True)
    col.operator("sdt.style_add", text="", icon="ADD")
    col.operator("sdt.style_remove", text="", icon="REMOVE")
    col.operator("sdt.style_use", text="", icon="CHECKMARK")


CLASSES = (SDT_OT_new_seed, SDT_OT_take_use_style, SDT_OT_style_add, SDT_OT_style_remove, SDT_OT_style_use,
           SDT_UL_styles)

__all__ = ["CLASSES", "draw_favourites", "draw_rows", "model_file", "take_row", "template_rows"]
