"""Writing F-curves in bulk (bpy + numpy; used by the bake): one ``foreach_set`` per curve, never a key at a time."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Quaternion

from .. import blender_compat
from ..core_link.core_path import ensure_importable

ensure_importable()

from sdt_core.lifting.rotations import continuous_quaternions  # noqa: E402


def key_curves(action: bpy.types.Action, data_path: str, frames: np.ndarray, values: np.ndarray,
                group: str) -> None:
    """One F-curve per column of ``values`` (F, K), keyed in bulk, linear between frames."""
    co = np.empty((len(frames), 2), dtype=np.float32)  # the keys' own type: foreach_set copies it directly
    co[:, 0] = frames
    linear = np.ones(len(frames), dtype=np.int32)  # LINEAR
    for index in range(values.shape[1]):
        curve = blender_compat.new_fcurve(action, data_path, index, group)
        curve.keyframe_points.add(len(frames))
        co[:, 1] = values[:, index]
        curve.keyframe_points.foreach_set("co", co.ravel())
        curve.keyframe_points.foreach_set("interpolation", linear)
        curve.update()


def rotation_tracks(pbone: bpy.types.PoseBone, quats: np.ndarray) -> tuple[str, np.ndarray]:
    """Local rotations ``(F, 4)`` as the F-curve data path and values of the bone's rotation mode.

    Quaternions are made sign-continuous (keys interpolate component-wise); Euler angles continuous through
    mathutils' compatible conversion.
    """
    path = f'pose.bones["{pbone.name}"]'
    mode = pbone.rotation_mode
    quats = np.asarray(quats, np.float64)
    if mode == "QUATERNION":
        return f"{path}.rotation_quaternion", continuous_quaternions(quats)
    if mode == "AXIS_ANGLE":
        out = []
        for q in quats:
            axis, angle = Quaternion(q).to_axis_angle()
            out.append((angle, *axis))
        return f"{path}.rotation_axis_angle", np.asarray(out)
    out, prev = [], None
    for q in quats:
        e = Quaternion(q).to_euler(mode, prev) if prev is not None else Quaternion(q).to_euler(mode)
        out.append(tuple(e))
        prev = e
    return f"{path}.rotation_euler", np.asarray(out)
