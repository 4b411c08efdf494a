"""The bake of a generated take, in steps: load its lifted tracks, bake them (``bake.bake_job.BakeJob``), then
layer the take on its NLA track with its sound (``take_result.place_take``).

``TakeBake.steps()`` yields the fraction done between small pieces of work, so the modal operator bakes under its
timer: the window redraws its progress and takes Esc between steps. ``cancel()`` at any point before the end (or an
error in any step) leaves the scene exactly as it was: no action, no track, no sound strip, the pose and the
active action as before. ``run()`` does it all at once (background mode, the batch).
"""

from __future__ import annotations

import json
from collections.abc import Generator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import bpy

from .. import blender_compat
from ..bake import bridge
from ..core_link.errors import RunnerError
from . import take_result

if TYPE_CHECKING:
    from rigs.rigmap import Detection
    from sdt_core.inference.template_choice import TemplateChoice

    from .properties import GenerateSettings


def take_action_name(audio: str, choice: TemplateChoice, template_info: dict) -> str:
    """The audio and the take: ``talk row 12``, ``talk row 3 seed 7`` (a random row), ``talk drift seed 5``,
    ``talk normal seed 2``.

    ``template_info`` is the take's record of its template (the row a random choice drew, the seed).
    """
    if choice.kind == "random":
        label = f"row {template_info.get('row')} seed {template_info.get('seed')}"
    elif choice.kind == "drift":
        label = f"{choice} seed {template_info.get('seed')}"
    elif choice.kind == "normal":
        label = f"normal seed {template_info.get('seed')}"
    elif choice.kind == "vector":
        label = f"vector {Path(choice.vector_path or '').stem}"
    else:
        label = str(choice)
    return f"{Path(audio).stem} {label.replace(':', ' ')}"[:63]


def bake_record(rigmap: Detection, report: bridge.BakeReport) -> dict[str, Any]:
    """What the bake used and how well the rig followed: kept on the action as ``action["sdt_bake"]`` (JSON)."""
    return {"rig_map": rigmap.name, "mapped": len(rigmap.mapped),
            "by_pattern": sorted(getattr(rigmap, "by_pattern", ())), "missing": list(rigmap.missing),
            **report.summary()}


class TakeBake:
    """The bake of the take at ``take_path`` (lifted by the core at the scene's fps) onto ``settings.armature``.

    Nothing in the scene changes until the first step; :attr:`action` and :attr:`placed` hold the result.
    """

    def __init__(self, context: bpy.types.Context, settings: GenerateSettings, rigmap: Detection,
                 take_path: str) -> None:
        from sdt_core.formats.take_file import load_take
        from sdt_core.lifting import load_lifted
        from sdt_core.worker.protocol import lifted_path

        lifted = load_lifted(lifted_path(take_path))
        if abs(lifted.fps - settings.fps) > 1e-6 * settings.fps:
            raise RunnerError(f"the core lifted the take at {lifted.fps:g} fps, not at the scene's "
                              f"{settings.fps:g}: the add-on and the core Python are of different versions")
        self.context, self.settings, self.rigmap, self.frames = context, settings, rigmap, lifted.num_frames
        self.obj = bpy.data.objects[settings.armature]
        anim = self.obj.animation_data
        self.previous = anim.action if anim is not None else None
        self.had_fake_user = self.previous.use_fake_user if self.previous is not None else False
        self.template_info = load_take(take_path).template_info
        name = settings.action_name or take_action_name(settings.audio, settings.template, self.template_info)
        self.job = bridge.BakeJob(self.obj, rigmap, lifted, start_frame=settings.start_frame, action_name=name)
        self.action: bpy.types.Action | None = None
        self.placed: take_result.PlacedTake | None = None

    def run(self) -> tuple[bpy.types.Action, take_result.PlacedTake]:
        """Every step at once (``BakeJob.run``, then the placing); the action and where the take went."""
        self.job.run()
        return self._place()

    def steps(self) -> Generator[float, None, None]:
        """Bake piece by piece (the fraction done after each), then place the take in one go and end: while a
        step is still to come the take is not placed, so a cancel between steps always undoes everything."""
        yield from self.job.steps()
        self._place()

    def _place(self) -> tuple[bpy.types.Action, take_result.PlacedTake]:
        """The baked action's record, and the take on its NLA track with its sound; a failure undoes the bake."""
        action = self.job.action
        if action is None:
            raise bridge.BridgeError("the bake made no action")
        settings = self.settings
        try:
            record = bake_record(self.rigmap, self.job.report)
            if settings.reduce_rotation_deg > 0:
                from ..bake.key_reduce import reduce_action

                record["key_reduction"] = reduce_action(self.obj, blender_compat.fcurves(action),
                                                        settings.reduce_rotation_deg,
                                                        settings.reduce_location).summary()
            action["sdt_bake"] = json.dumps(record)  # the batch summary reads it
            self.placed = take_result.place_take(self.context.scene, self.obj, action, self.previous,
                                                 self.had_fake_user, self.settings, self.frames, self.template_info)
        except BaseException:
            self.job.undo()
            raise
        self.action = action
        return action, self.placed

    def cancel(self) -> None:
        """Undo whatever the steps so far did, a finished bake not yet placed too (nothing once it is placed)."""
        if self.placed is None:
            self.job.undo()

    @property
    def report(self) -> bridge.BakeReport:
        return self.job.report


__all__ = ["TakeBake", "bake_record", "take_action_name"]
