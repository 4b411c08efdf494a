"""Measure a rig's rest pose, resolve its map and bake a lifted take onto it: the entry of ``bake/``.

``measure_rig`` reads the rest pose through the arm chains and the character's frame (``rig_geometry``) into
``RigMeasurements`` in rig space (Z up, facing −Y), which the core lifts onto. ``apply_lifted`` bakes the lifted
take as one new action (``bake_job.BakeJob``: every channel computed, no helper objects, no IK constraints);
``bake_lifted`` does the same and also returns the job's report (reach check, warnings). On any error nothing the
bake made survives and the previous action, mode, switches and frame are restored.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import bpy

from .bake_job import IK_FK_SWITCH, REACH_WARNING, BakeJob, BakeReport, unique_action_name
from .rig_access import BridgeError
from .rig_geometry import measure_rig

if TYPE_CHECKING:
    from rigs.rigmap import Detection
    from sdt_core.lifting import LiftedTake

log = logging.getLogger(__name__)

HELPER_PREFIX = "SDT_tmp_"  # the prefix temporary objects and actions had; the bake makes none any more
__all__ = ["HELPER_PREFIX", "IK_FK_SWITCH", "REACH_WARNING", "BakeJob", "BakeReport", "BridgeError", "apply_lifted",
           "bake_lifted", "measure_rig", "resolve_rigmap", "unique_action_name"]


def bake_lifted(armature_obj: bpy.types.Object, rigmap: Detection, lifted: LiftedTake, *, start_frame: int,
                action_name: str) -> tuple[bpy.types.Action, BakeReport]:
    """Bake ``lifted`` (at the scene's fps) as a new action from ``start_frame``; the action and the report."""
    job = BakeJob(armature_obj, rigmap, lifted, start_frame=start_frame, action_name=action_name)
    return job.run(), job.report


def apply_lifted(armature_obj: bpy.types.Object, rigmap: Detection, lifted: LiftedTake, *, start_frame: int,
                 action_name: str) -> bpy.types.Action:
    """Bake ``lifted`` (already at the scene's fps) onto the armature as a new action starting at ``start_frame``.

    The new action is named ``action_name`` (or ``action_name.001``... if taken) and assigned; the previous action
    gets a fake user. On failure nothing created survives and the previous state is restored.
    """
    return bake_lifted(armature_obj, rigmap, lifted, start_frame=start_frame, action_name=action_name)[0]


def resolve_rigmap(armature_obj: bpy.types.Object, mode: str = "AUTO", builtin: str = "",
                   path: str = "") -> Detection:
    """The rig map of an armature as a ``rigs.rigmap.Detection``: detected, a built-in one by name, or a file.

    A map whose roles contradict the armature's hierarchy (a forearm above its upper arm) raises RigMapError.
    """
    from rigs.rigmap import builtin_maps, check_order, detect_map, load_map, match_map

    names = [b.name for b in armature_obj.data.bones]
    if mode == "BUILTIN":
        maps = builtin_maps()
        if builtin not in maps:
            raise BridgeError(f"no built-in rig map {builtin!r}; built-in maps: {', '.join(sorted(maps))}")
        detection = match_map(maps[builtin], names)
    elif mode == "FILE":
        detection = match_map(load_map(bpy.path.abspath(path)), names)
    else:
        detection = detect_map(names)
    parents = {b.name: b.parent.name if b.parent else None for b in armature_obj.data.bones}
    check_order(detection.mapped, parents, detection.rigmap.source if detection.rigmap else detection.name)
    return detection
