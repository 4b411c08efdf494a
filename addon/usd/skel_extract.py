"""Reads an armature, its skinned meshes and its animation out of Blender into a ``SkelScene`` (numpy, no pxr).

The scene is what the USD writer (``sdt_core.usdskel``) turns into UsdSkel prims. Everything is in the armature's
own space (Blender convention, column vectors): bind transforms are ``Bone.matrix_local``, rest transforms the
parent-relative rest matrices, and each frame's local transforms come from the **evaluated** pose
(``PoseBone.matrix``, constraints and drivers included), so what is exported is what Blender shows.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import bpy
import numpy as np

from .. import blender_compat
from ..core_link.core_path import ensure_importable
from ..errors import AddonError

ensure_importable()

from sdt_core.lifting.rotations import continuous_quaternions, matrix_to_quaternion  # noqa: E402
from sdt_core.usdskel.scene import SkelMesh, SkelScene  # noqa: E402

MAX_INFLUENCES = 4


class ExtractError(AddonError):
    """The armature or its meshes cannot be exported; the message says why."""


def joint_order(arm: bpy.types.Armature) -> list[bpy.types.Bone]:
    """Bones depth-first from the roots: every parent comes before its children."""
    order: list[bpy.types.Bone] = []

    def visit(bone: bpy.types.Bone) -> None:
        order.append(bone)
        for child in bone.children:
            visit(child)

    for bone in arm.bones:
        if bone.parent is None:
            visit(bone)
    return order


def _matrices(values: Iterable[Any]) -> np.ndarray:
    return np.array([[list(row) for row in m] for m in values], dtype=np.float64)


def _local(armature_space: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(..., J, 4, 4) armature-space joint matrices -> parent-relative ones (roots keep theirs)."""
    local = armature_space.copy()
    has_parent = parents >= 0
    if has_parent.any():
        parent_inv = np.linalg.inv(armature_space[..., parents[has_parent], :, :])
        local[..., has_parent, :, :] = parent_inv @ armature_space[..., has_parent, :, :]
    return local


def decompose(local: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(..., 4, 4) -> translations (..., 3), unit quaternions w,x,y,z (..., 4), scales (..., 3)."""
    translations = local[..., :3, 3]
    basis = local[..., :3, :3]
    scales = np.linalg.norm(basis, axis=-2)
    rotation = basis / np.where(scales > 1e-12, scales, 1.0)[..., None, :]
    negative = np.linalg.det(rotation) < 0.0  # a mirrored joint: fold the flip into the X scale
    if negative.any():
        scales[negative, 0] *= -1.0
        rotation[negative, :, 0] *= -1.0
    return translations, matrix_to_quaternion(rotation), scales


def skinned_meshes(armature_obj: bpy.types.Object) -> list[bpy.types.Object]:
    """Mesh objects deformed by the armature (an Armature modifier on it) or parented to one of its bones."""
    found = []
    for obj in bpy.data.objects:
        if obj.type != "MESH":
            continue
        by_modifier = any(m.type == "ARMATURE" and m.object is armature_obj for m in obj.modifiers)
        by_bone = obj.parent is armature_obj and obj.parent_type == "BONE" and obj.parent_bone
        if by_modifier or by_bone:
            found.append(obj)
    return sorted(found, key=lambda o: o.name)


def _mesh_weights(obj: bpy.types.Object, mesh: bpy.types.Mesh, joint_index: dict[str, int],
                  rigid_joint: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex joint indices and normalised weights (V, K), the strongest ``MAX_INFLUENCES`` kept."""
    group_joint = {g.index: joint_index.get(g.name) for g in obj.vertex_groups}
    rows: list[list[tuple[float, int]]] = []
    for vertex in mesh.vertices:
        pairs = [(g.weight, joint) for g in vertex.groups
                 if g.weight > 0.0 and (joint := group_joint.get(g.group)) is not None]
        pairs.sort(reverse=True)
        rows.append(pairs[:MAX_INFLUENCES])
    k = max([len(r) for r in rows] + [1])
    indices = np.zeros((len(rows), k), dtype=np.int32)
    weights = np.zeros((len(rows), k), dtype=np.float64)
    unweighted = 0
    for v, pairs in enumerate(rows):
        if not pairs:
            unweighted += 1
            if rigid_joint is None:
                continue
            pairs = [(1.0, rigid_joint)]
        total = sum(w for w, _ in pairs)
        for slot, (w, j) in enumerate(pairs):
            indices[v, slot] = j
            weights[v, slot] = w / total
    if unweighted and rigid_joint is None:
        raise ExtractError(f"mesh {obj.name!r}: {unweighted} of {len(rows)} vertices have no weight for any bone "
                           "of the armature; weight them (or parent the mesh to a bone)")
    return indices, weights


def _mesh(obj: bpy.types.Object, armature_obj: bpy.types.Object, joint_index: dict[str, int]) -> SkelMesh:
    mesh = obj.data
    to_armature = np.array(armature_obj.matrix_world.inverted() @ obj.matrix_world, dtype=np.float64)
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3) @ to_armature[:3, :3].T + to_armature[:3, 3]
    counts = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("loop_total", counts)
    indices = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", indices)
    if len(counts) == 0:
        raise ExtractError(f"mesh {obj.name!r} has no faces")
    normals = blender_compat.corner_normals(mesh)
    if normals is not None:
        normal_matrix = np.linalg.inv(to_armature[:3, :3]).T
        normals = normals @ normal_matrix.T
        normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    rigid = joint_index.get(obj.parent_bone) if obj.parent_type == "BONE" else None
    has_modifier = any(m.type == "ARMATURE" and m.object is armature_obj for m in obj.modifiers)
    if has_modifier:
        joints, weights = _mesh_weights(obj, mesh, joint_index, rigid)
    else:  # parented to a bone: every vertex follows it rigidly
        joints = np.full((len(mesh.vertices), 1), rigid, dtype=np.int32)
        weights = np.ones((len(mesh.vertices), 1))
    color = None
    material = obj.active_material
    if material is not None:
        color = np.array(material.diffuse_color[:3], dtype=np.float64)
    return SkelMesh(name=obj.name, points=co, face_vertex_counts=counts, face_vertex_indices=indices,
                    joint_indices=joints, joint_weights=weights, normals=normals, display_color=color)


def sample_pose(armature_obj: bpy.types.Object, bones: list[bpy.types.Bone], frames: list[int],
                progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """(F, J, 4, 4) evaluated armature-space pose matrices at ``frames`` (the scene's frame is put back);
    ``progress(done, total)`` is called every 24 frames."""
    scene = bpy.context.scene
    current = scene.frame_current
    pbones = [armature_obj.pose.bones[b.name] for b in bones]
    out = np.empty((len(frames), len(bones), 4, 4))
    try:
        for f, frame in enumerate(frames):
            scene.frame_set(frame)
            out[f] = _matrices(pb.matrix for pb in pbones)
            if progress is not None and (f % 24 == 0 or f == len(frames) - 1):
                progress(f + 1, len(frames))
    finally:
        scene.frame_set(current)
    return out


def extract_scene(armature_obj: bpy.types.Object, frame_start: int, frame_end: int, *,
                  audio_path: str | None = None, audio_start_frame: int = 1,
                  progress: Callable[[int, int], None] | None = None) -> SkelScene:
    """The armature, its skinned meshes and its evaluated animation over ``frame_start..frame_end``."""
    if armature_obj is None or armature_obj.type != "ARMATURE":
        raise ExtractError("USD export needs an armature object")
    if frame_end < frame_start:
        raise ExtractError(f"empty frame range {frame_start}..{frame_end}")
    bones = joint_order(armature_obj.data)
    if not bones:
        raise ExtractError(f"armature {armature_obj.name!r} has no bones")
    index = {b.name: i for i, b in enumerate(bones)}
    parents = np.array([index[b.parent.name] if b.parent is not None else -1 for b in bones], dtype=np.int32)
    bind = _matrices(b.matrix_local for b in bones)
    rest = _local(bind, parents)
    frames = list(range(frame_start, frame_end + 1))
    local = _local(sample_pose(armature_obj, bones, frames, progress), parents)
    translations, rotations, scales = decompose(local)
    meshes = [_mesh(obj, armature_obj, index) for obj in skinned_meshes(armature_obj)]
    action = armature_obj.animation_data.action if armature_obj.animation_data else None
    scene = bpy.context.scene
    render = scene.render
    if audio_path is not None:
        audio_path = str(Path(bpy.path.abspath(audio_path)).resolve())
    result = SkelScene(
        name=armature_obj.name, fps=render.fps / render.fps_base, start_frame=frame_start, end_frame=frame_end,
        meters_per_unit=scene.unit_settings.scale_length or 1.0,
        root_transform=np.array(armature_obj.matrix_world, dtype=np.float64),
        joint_names=[b.name for b in bones], joint_parents=parents, bind_transforms=bind, rest_transforms=rest,
        frames=np.array(frames, dtype=np.int64), translations=translations,
        rotations=continuous_quaternions(rotations), scales=scales,
        animation_name=action.name if action is not None else f"{armature_obj.name}_pose",
        meshes=meshes, audio_path=audio_path, audio_start_frame=audio_start_frame)
    result.validate()
    return result


def scene_sound(scene: bpy.types.Scene, frame_start: int, frame_end: int) -> tuple[str, int] | None:
    """(file, start frame) of the sequencer's sound strip that overlaps the range first, or None."""
    if scene.sequence_editor is None:
        return None
    sounds = [s for s in blender_compat.sequencer_strips(scene) if getattr(s, "sound", None) is not None and not s.mute
              and s.frame_final_start <= frame_end and s.frame_final_end > frame_start]
    if not sounds:
        return None
    strip = min(sounds, key=lambda s: (s.frame_start, s.channel))
    return bpy.path.abspath(strip.sound.filepath), int(strip.frame_start)
