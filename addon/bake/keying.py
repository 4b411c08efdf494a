"""Writing F-curves in bulk and baking with visual keying (bpy + numpy; used by ``bridge.apply_lifted``)."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Quaternion

from .. import blender_compat


def key_curves(action: bpy.types.Action, data_path: str, frames: np.ndarray, values: np.ndarray,
                group: str) -> None:
    """One F-curve per column of ``values`` (F, K), keyed in bulk, linear between frames."""
    for index in range(values.shape[1]):
        curve = blender_compat.new_fcurve(action, data_path, index, group)
        curve.keyframe_points.add(len(frames))
        co = np.empty((len(frames), 2), dtype=np.float64)
        co[:, 0] = frames
        co[:, 1] = values[:, index]
        curve.keyframe_points.foreach_set("co", co.ravel())
        curve.keyframe_points.foreach_set("interpolation", [1] * len(frames))  # LINEAR
        curve.update()

def rotation_tracks(pbone: bpy.types.PoseBone, quats: list[Quaternion]) -> tuple[str, np.ndarray]:
    """Local rotations as the F-curve data path and values of the bone's rotation mode."""
    path = f'pose.bones["{pbone.name}"]'
    mode = pbone.rotation_mode
    if mode == "QUATERNION":
        out, prev = [], None
        for q in quats:
            q = q.copy()
            if prev is not None and prev.dot(q) < 0:
                q.negate()
            out.append(tuple(q))
            prev = q
        return f"{path}.rotation_quaternion", np.asarray(out)
    if mode == "AXIS_ANGLE":
        out = []
        for q in quats:
            axis, angle = q.to_axis_angle()
            out.append((angle, *axis))
        return f"{path}.rotation_axis_angle", np.asarray(out)
    out, prev = [], None
    for q in quats:
        e = q.to_euler(mode, prev) if prev is not None else q.to_euler(mode)
        out.append(tuple(e))
        prev = e
    return f"{path}.rotation_euler", np.asarray(out)

def bake_visual(obj: bpy.types.Object, bones: list[str], frame_start: int, frame_end: int) -> bpy.types.Action:
    """Visual keying of ``bones`` over the frames into a new action, written in bulk.

    For each frame the scene is evaluated (constraints and all) and each bone's visual transform is read in its
    local space, exactly as ``nla.bake(visual_keying=True)`` does; but the keys are written once per F-curve with
    ``foreach_set``. Blender 3.4's bake inserts them one by one, which grows with the curve: 28.5 s for 60 s of
    speech on the default character, against about 1 s this way.
    """
    scene = bpy.context.scene
    pbones = [obj.pose.bones[name] for name in dict.fromkeys(bones)]  # each bone once, in order
    frames = np.arange(frame_start, frame_end + 1, dtype=np.float64)
    loc = np.empty((len(pbones), len(frames), 3))
    scale = np.empty_like(loc)
    rots: list[list[Quaternion]] = [[] for _ in pbones]
    for i, frame in enumerate(range(frame_start, frame_end + 1)):
        scene.frame_set(frame)
        for j, pbone in enumerate(pbones):
            local = obj.convert_space(pose_bone=pbone, matrix=pbone.matrix, from_space="POSE", to_space="LOCAL")
            t, q, s = local.decompose()
            loc[j, i], scale[j, i] = t, s
            rots[j].append(q)
    action = blender_compat.new_action("baked", obj)
    for j, pbone in enumerate(pbones):
        path = f'pose.bones["{pbone.name}"]'
        key_curves(action, f"{path}.location", frames, loc[j], pbone.name)
        rot_path, values = rotation_tracks(pbone, rots[j])
        key_curves(action, rot_path, frames, values, pbone.name)
        key_curves(action, f"{path}.scale", frames, scale[j], pbone.name)
    blender_compat.assign_action(obj, action)
    return action
