"""The generation in progress, as the panel shows it: a progress bar with the stage's name, and Cancel.

The modal generate operator publishes its stage and fraction here each tick (:func:`update`) and asks
:func:`cancel_requested` whether the panel's Cancel was pressed; the Cancel operator only sets that flag, so the
operator cancels itself at its next tick, whatever stage it is at (starting the core, generating, lifting, baking).
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

from .. import blender_compat

# The stages' names for people (the worker's names are the keys; unknown stages show as they come).
STAGE_LABELS = {"starting": "Starting the core", "loading model": "Loading the model", "generating": "Generating",
                "lifting": "Lifting to 3-D", "baking": "Baking"}


@dataclass
class RunStatus:
    """Where the run is: the stage's name, ``done``/``total`` within it, the whole run's fraction (0..1)."""

    stage: str = "starting"
    done: int = 0
    total: int = 0
    fraction: float = 0.0
    cancel: bool = False

    def label(self) -> str:
        name = STAGE_LABELS.get(self.stage, self.stage.capitalize())
        part = f" {self.done}/{self.total}" if self.total > 1 else ""
        return f"{name}{part} ({round(100 * self.fraction)} %)"


_CURRENT: list[RunStatus] = []  # the run in progress (one at a time), empty when none


def current() -> RunStatus | None:
    return _CURRENT[0] if _CURRENT else None


def begin() -> RunStatus:
    _CURRENT[:] = [RunStatus()]
    return _CURRENT[0]


def update(context: bpy.types.Context, stage: str, done: int, total: int, fraction: float) -> None:
    """The run's state for the panel, and a redraw of the sidebars that show it."""
    status = current()
    if status is None:
        return
    status.stage, status.done, status.total, status.fraction = stage, done, total, fraction
    wm = context.window_manager
    if hasattr(wm, "sdt_progress"):
        wm.sdt_progress = fraction
    _redraw(context)


def end(context: bpy.types.Context) -> None:
    _CURRENT.clear()
    _redraw(context)


def cancel_requested() -> bool:
    status = current()
    return status is not None and status.cancel


def _redraw(context: bpy.types.Context) -> None:
    for window in context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


class SDT_OT_cancel_generation(bpy.types.Operator):
    """Stop the gesture generation in progress; nothing is changed"""

    bl_idname = "sdt.cancel_generation"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, _context: bpy.types.Context) -> bool:
        return current() is not None

    def execute(self, _context: bpy.types.Context) -> set[str]:
        status = current()
        if status is None:
            return {"CANCELLED"}
        status.cancel = True
        return {"FINISHED"}


def draw(layout: bpy.types.UILayout, context: bpy.types.Context) -> bool:
    """The progress bar and Cancel while a run is in progress; False (nothing drawn) otherwise."""
    status = current()
    if status is None:
        return False
    col = layout.column(align=True)
    blender_compat.progress_bar(col, context.window_manager, "sdt_progress", status.fraction, status.label())
    col.operator("sdt.cancel_generation", icon="CANCEL",
                 text="Cancelling..." if status.cancel else "Cancel (Esc)")
    return True


def register_progress_property() -> None:
    """``WindowManager.sdt_progress``: the fraction the 3.x panel shows as a read-only slider (not saved)."""
    bpy.types.WindowManager.sdt_progress = bpy.props.FloatProperty(
        name="Progress", min=0.0, max=1.0, subtype="FACTOR",
        description="How far the gesture generation in progress is")


def unregister_progress_property() -> None:
    del bpy.types.WindowManager.sdt_progress


__all__ = ["STAGE_LABELS", "RunStatus", "SDT_OT_cancel_generation", "begin", "cancel_requested", "current", "draw",
           "end", "register_progress_property", "unregister_progress_property", "update"]
