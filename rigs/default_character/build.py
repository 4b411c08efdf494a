"""Build the default character ``SDT_Character`` from nothing: armature, skinned body mesh, materials (bpy script).

This script GENERATES ``rigs/default_character/character.blend``; do not edit that file by hand. Regenerate it with
Blender 3.4, the oldest supported version, so that every later version (4.x, 5.x) can open the file:

    blender -b --factory-startup --python rigs/default_character/build.py \
        -- --out rigs/default_character/character.blend

It also runs with the bpy module (``.venv/bin/python rigs/default_character/build.py --out character.blend``),
but a file saved by Blender 5.0 does not open in 3.4. The geometry comes from the pure modules
``skeleton.py`` (bones) and ``mesh.py`` (mesh and weights) beside it; docs/rigs.md describes both.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import bpy

if __name__ == "__main__" or not __package__:  # run as a script: make the repository's `rigs` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from rigs.default_character import BODY_NAME, NAME
from rigs.default_character.mesh import MATERIALS, MeshData, body
from rigs.default_character.skeleton import COLLECTIONS, skeleton

FORMAT_VERSION = 1
COMMAND = ("blender -b --factory-startup --python rigs/default_character/build.py "
           "-- --out rigs/default_character/character.blend")
README = f"""SDT default character (sdt-gestures), format version {FORMAT_VERSION}.

GENERATED FILE: made by rigs/default_character/build.py; do not edit by hand. Regenerate with Blender 3.4
(the oldest supported version, so that 3.4 to 5.x all open it), from the repository root:

    {COMMAND}

Objects: armature '{NAME}' (bones named after the lifting roles, map rigs/maps/default.json) and mesh
'{BODY_NAME}' (Armature modifier, one vertex group per bone). Metres, Z up, facing -Y, left = +X,
A-pose (upper arms 45 degrees down). Bone axes: Y along the bone, +X rotation flexes. See docs/rigs.md.
"""
HAS_BONE_COLLECTIONS = bpy.app.version >= (4, 0, 0)


def _add_bones(arm_obj: bpy.types.Object) -> None:
    bpy.context.view_layer.objects.active = arm_obj
    bpy.ops.object.mode_set(mode="EDIT")
    edit_bones = arm_obj.data.edit_bones
    for spec in skeleton():
        bone = edit_bones.new(spec.name)
        bone.head, bone.tail = spec.head, spec.tail
        bone.align_roll(spec.z_axis)
        if spec.parent:
            bone.parent = edit_bones[spec.parent]
            bone.use_connect = spec.connected
    bpy.ops.object.mode_set(mode="OBJECT")


def _group_bones(arm_obj: bpy.types.Object) -> None:
    """Bone collections on 4.0+; on 3.x armature layers plus bone groups of the same names (4.0 converts both)."""
    armature, where = arm_obj.data, {spec.name: spec.collection for spec in skeleton()}
    if HAS_BONE_COLLECTIONS:
        collections = {name: armature.collections.new(name) for name in COLLECTIONS}
        for bone in armature.bones:
            collections[where[bone.name]].assign(bone)
        return
    groups = {name: arm_obj.pose.bone_groups.new(name=name) for name in COLLECTIONS}
    for bone in armature.bones:
        index = COLLECTIONS.index(where[bone.name])
        bone.layers = [i == index for i in range(32)]
        arm_obj.pose.bones[bone.name].bone_group = groups[where[bone.name]]
    armature.layers = [i < len(COLLECTIONS) for i in range(32)]


def _materials() -> list[bpy.types.Material]:
    materials = []
    for name, colour in MATERIALS.items():
        material = bpy.data.materials.new(name)
        material.diffuse_color = colour
        if material.node_tree is None:  # 3.x: a node tree only on request; 5.0 always has one
            material.use_nodes = True
        shader = material.node_tree.nodes.get("Principled BSDF")
        if shader is not None:
            shader.inputs["Base Color"].default_value = colour
            shader.inputs["Roughness"].default_value = 0.6
        materials.append(material)
    return materials


def _fill_mesh(mesh: bpy.types.Mesh, data: MeshData) -> None:
    import bmesh  # the bpy module only provides bmesh once bpy is imported

    mesh.from_pydata(data.verts, [], data.faces)
    work = bmesh.new()
    work.from_mesh(mesh)
    bmesh.ops.recalc_face_normals(work, faces=work.faces)
    work.to_mesh(mesh)
    work.free()
    mesh.polygons.foreach_set("material_index", data.materials)
    mesh.polygons.foreach_set("use_smooth", [True] * len(mesh.polygons))
    mesh.update()


def _skin(body_obj: bpy.types.Object, arm_obj: bpy.types.Object, data: MeshData) -> None:
    groups = {}
    for index, weights in enumerate(data.weights):
        for bone, weight in weights.items():
            if bone not in groups:
                groups[bone] = body_obj.vertex_groups.new(name=bone)
            groups[bone].add([index], weight, "REPLACE")
    modifier = body_obj.modifiers.new("Armature", "ARMATURE")
    modifier.object = arm_obj
    modifier.use_vertex_groups, modifier.use_bone_envelopes = True, False
    body_obj.parent = arm_obj


def _readme() -> None:
    text = bpy.data.texts.get("README") or bpy.data.texts.new("README")
    text.clear()
    text.write(README)
    text.use_fake_user = True


def build(scene: bpy.types.Scene | None = None) -> bpy.types.Object:
    """Add the character to a scene (the current one by default) in a collection ``SDT_Character``; returns the
    armature object. Assumes the scene has no ``SDT_Character`` yet: Blender would rename the new objects."""
    scene = scene or bpy.context.scene
    collection = bpy.data.collections.new(NAME)
    scene.collection.children.link(collection)
    arm_obj = bpy.data.objects.new(NAME, bpy.data.armatures.new(NAME))
    collection.objects.link(arm_obj)
    arm_obj.show_in_front = True
    arm_obj["sdt_rigmap"] = "default"
    arm_obj["sdt_format_version"] = FORMAT_VERSION
    _add_bones(arm_obj)
    _group_bones(arm_obj)
    data = body()
    mesh = bpy.data.meshes.new(BODY_NAME)
    _fill_mesh(mesh, data)
    for material in _materials():
        mesh.materials.append(material)
    body_obj = bpy.data.objects.new(BODY_NAME, mesh)
    collection.objects.link(body_obj)
    _skin(body_obj, arm_obj, data)
    _readme()
    return arm_obj


def save(path: str | Path) -> Path:
    """Save the open file to ``path`` (compressed); returns the absolute path."""
    path = Path(path).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    paths = bpy.context.preferences.filepaths
    versions, paths.save_version = paths.save_version, 0  # no .blend1 backup next to a generated file
    try:
        bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=True, check_existing=False)
    finally:
        paths.save_version = versions
    return path


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="rigs/default_character/build.py", description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the .blend file to write, e.g. character.blend")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    arm_obj = build()
    built = time.perf_counter() - start
    path = save(args.out)
    print(f"built {NAME} in Blender {bpy.app.version_string}: {len(arm_obj.data.bones)} bones, "
          f"{len(bpy.data.objects[BODY_NAME].data.vertices)} vertices in {built:.2f} s; "
          f"saved {path} ({path.stat().st_size} bytes) in {time.perf_counter() - start:.2f} s total")
    return 0


def script_args() -> list[str]:
    """Arguments after ``--`` (Blender binary), or after the script name (``python script.py ...``, bpy module)."""
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1:]
    return sys.argv[1:] if sys.argv and sys.argv[0].endswith(".py") else []


if __name__ == "__main__":
    sys.exit(main(script_args()))
