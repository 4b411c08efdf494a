"""Rigs the tests build in code: a 3ds-Max-Biped-style character no map was written for, a generated Rigify rig,
and a mannequin skin of capsules for a rig that has no mesh (so that a render shows the pose).

The Biped rig is built the way an FBX export of a Max Biped arrives in Blender: centimetres under an object
scaled by 0.01 and turned 90 degrees about X (the armature's own space is Y up, facing +Z), Biped names
(``Bip01 L UpperArm``, ``Bip01 L Forearm``, ``Bip01 L Finger01``), clavicles hanging from the neck, twist links
beside the upper arm and the forearm (``Bip01 L UpperArmTwist``, ``Bip01 L ForeTwist``) and nub leaves, T-pose,
long arms for its shoulders (upper arm 0.97 shoulder widths, as the issue's Biped rig had) and bone rolls that
leave no local axis to guess: fingers roll one way on the left and the other on the right.
"""

from __future__ import annotations

import math

import bmesh
import bpy
from mathutils import Matrix, Vector

BIPED = "Bip01"
# (name, parent, head, tail, roll in degrees), Y-up centimetres, the character facing +Z, its left +X. The left
# side only; the right side is mirrored (x -> -x, " L " -> " R ", roll negated).
_SPINE = (
    ("Bip01", None, (0, 95, 0), (0, 100, 0), 0),
    ("Bip01 Pelvis", "Bip01", (0, 95, 0), (0, 103, 0), 90),
    ("Bip01 Spine", "Bip01 Pelvis", (0, 103, -1), (0, 115, -1), 90),
    ("Bip01 Spine1", "Bip01 Spine", (0, 115, -1), (0, 127, -2), 90),
    ("Bip01 Spine2", "Bip01 Spine1", (0, 127, -2), (0, 139, -2), 90),
    ("Bip01 Neck", "Bip01 Spine2", (0, 143, -2), (0, 150, -1), 90),
    ("Bip01 Head", "Bip01 Neck", (0, 150, -1), (0, 165, 0), 90),
    ("Bip01 HeadNub", "Bip01 Head", (0, 165, 0), (0, 172, 0), 90),
)
_ARM = (
    ("Bip01 L Clavicle", "Bip01 Neck", (2, 143, -2), (15, 142, -3), 180),
    ("Bip01 L UpperArm", "Bip01 L Clavicle", (15, 142, -3), (44, 142, -3), 45),
    ("Bip01 L UpperArmTwist", "Bip01 L UpperArm", (15, 142, -3), (29, 142, -3), 45),
    ("Bip01 L UpperArmTwist1", "Bip01 L UpperArm", (29, 142, -3), (44, 142, -3), 45),
    ("Bip01 L Forearm", "Bip01 L UpperArm", (44, 142, -3), (69, 142, -2), -30),
    ("Bip01 L ForeTwist", "Bip01 L Forearm", (44, 142, -2), (56, 142, -2), -30),
    ("Bip01 L ForeTwist1", "Bip01 L Forearm", (56, 142, -2), (69, 142, -2), -30),
    ("Bip01 L Hand", "Bip01 L Forearm", (69, 142, -2), (78, 142, -2), 100),
    ("Bip01 L Thigh", "Bip01 Pelvis", (9, 95, 0), (9, 52, 1), 0),
    ("Bip01 L Calf", "Bip01 L Thigh", (9, 52, 1), (9, 8, -2), 0),
    ("Bip01 L Foot", "Bip01 L Calf", (9, 8, -2), (9, 1, 12), 0),
    ("Bip01 L Toe0", "Bip01 L Foot", (9, 1, 12), (9, 1, 17), 0),
)
# Fingers along +X from the knuckles (knuckle x, z); the thumb from the wrist's front, forward and out.
_FINGERS = ((1, 76.5, 2.5, (3.5, 2.5, 2.0)), (2, 77.5, 0.3, (4.0, 2.8, 2.2)), (3, 77.0, -1.8, (3.7, 2.6, 2.0)),
            (4, 76.0, -3.6, (3.0, 2.0, 1.8)))


def _left_bones() -> list[tuple]:
    out = list(_ARM)
    out.append(("Bip01 L Finger0", "Bip01 L Hand", (70.5, 141, 1.0), (73.5, 140, 4.0), 60))
    out.append(("Bip01 L Finger01", "Bip01 L Finger0", (73.5, 140, 4.0), (76.0, 139.6, 5.2), 60))
    out.append(("Bip01 L Finger02", "Bip01 L Finger01", (76.0, 139.6, 5.2), (78.2, 139.3, 6.0), 60))
    out.append(("Bip01 L Finger0Nub", "Bip01 L Finger02", (78.2, 139.3, 6.0), (79.2, 139.2, 6.3), 60))
    for index, x, z, lengths in _FINGERS:
        parent, head = "Bip01 L Hand", x
        for joint, length in zip(("", "1", "2"), lengths, strict=True):
            name = f"Bip01 L Finger{index}{joint}"
            out.append((name, parent, (head, 142, z), (head + length, 142, z), 90))
            parent, head = name, head + length
        out.append((f"Bip01 L Finger{index}Nub", parent, (head, 142, z), (head + 1.0, 142, z), 90))
    return out


def _mirror(bone: tuple) -> tuple:
    name, parent, head, tail, roll = bone
    right = name.replace(" L ", " R ")
    return (right, parent and parent.replace(" L ", " R "), (-head[0], head[1], head[2]), (-tail[0], tail[1], tail[2]),
            -roll)


def biped_bones() -> list[tuple]:
    """Every bone of the Biped-style rig: (name, parent, head, tail, roll degrees) in armature space (cm, Y up)."""
    left = _left_bones()
    return [*_SPINE, *left, *(_mirror(b) for b in left)]


def build_biped(name: str = BIPED, skin: bool = True) -> bpy.types.Object:
    """The Biped-style armature (and, with ``skin``, a capsule mannequin skinned to it) in the current scene."""
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    obj.matrix_world = Matrix.Rotation(math.radians(90.0), 4, "X") @ Matrix.Scale(0.01, 4)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    edit = data.edit_bones
    for bone_name, parent, head, tail, roll in biped_bones():
        bone = edit.new(bone_name)
        bone.head, bone.tail, bone.roll = head, tail, math.radians(roll)
        if parent:
            bone.parent = edit[parent]
    bpy.ops.object.mode_set(mode="OBJECT")
    if skin:
        skin_with_capsules(obj, [b.name for b in data.bones if not b.name.endswith(("Nub", "Twist", "Twist1"))])
    return obj


def _radius(name: str, length: float) -> float:
    lowered = name.lower()
    for key, r in (("head", 0.45), ("spine", 0.75), ("chest", 0.75), ("pelvis", 0.8), ("hips", 0.8), ("neck", 0.35),
                   ("clavicle", 0.25), ("shoulder", 0.25), ("thigh", 0.2), ("calf", 0.15), ("shin", 0.15),
                   ("upper", 0.17), ("fore", 0.14), ("hand", 0.35), ("palm", 0.35), ("foot", 0.25)):
        if key in lowered:
            return r * length
    return 0.3 * length


def skin_with_capsules(obj: bpy.types.Object, names: list[str]) -> bpy.types.Object:
    """A mesh of one capsule (a UV sphere stretched along the bone) per named bone, each weighted 1 to its bone,
    parented to the armature with an Armature modifier: a mannequin that renders any rig's pose."""
    mesh = bpy.data.meshes.new(f"{obj.name}_skin")
    body = bpy.data.objects.new(f"{obj.name}_skin", mesh)
    bpy.context.scene.collection.objects.link(body)
    bm = bmesh.new()
    weights = bm.verts.layers.deform.verify()  # in bmesh: its vertex order is not creation order
    for index, name in enumerate(names):
        body.vertex_groups.new(name=name)
        bone = obj.data.bones[name]
        head, tail = Vector(bone.head_local), Vector(bone.tail_local)
        length = max((tail - head).length, 1e-6)
        radius = max(_radius(name, length), 0.2 * length)
        verts = bmesh.ops.create_uvsphere(bm, u_segments=12, v_segments=8, radius=1.0)["verts"]
        shape = (Matrix.Translation((head + tail) / 2) @ bone.matrix_local.to_3x3().to_4x4()
                 @ Matrix.Diagonal((radius, 0.5 * length + 0.5 * radius, radius, 1.0)))
        bmesh.ops.transform(bm, matrix=shape, verts=verts)
        for vert in verts:
            vert[weights][index] = 1.0
    bm.to_mesh(mesh)
    bm.free()
    body.parent = obj
    body.matrix_parent_inverse = Matrix.Identity(4)
    modifier = body.modifiers.new("Armature", "ARMATURE")
    modifier.object = obj
    return body


def build_rigify(skin: bool = True) -> bpy.types.Object:
    """A rig generated by Rigify from its human metarig (Rigify must be enabled), skinned with capsules on its
    deform bones; the metarig is removed."""
    bpy.ops.object.armature_human_metarig_add()
    metarig = bpy.context.active_object
    bpy.ops.pose.rigify_generate()
    rig = next(o for o in bpy.data.objects if o.type == "ARMATURE" and o is not metarig)
    bpy.data.objects.remove(metarig, do_unlink=True)
    bpy.context.view_layer.update()
    if skin:
        face = ("lip", "lid", "brow", "cheek", "nose", "ear.", "tongue", "chin", "jaw", "forehead", "temple",
                "teeth", "breast", "pelvis", "palm", "eye")
        deform = [b.name for b in rig.data.bones if b.use_deform and b.name.startswith("DEF-")
                  and not b.name[4:].startswith(face)]
        skin_with_capsules(rig, deform)
    return rig


__all__ = ["BIPED", "biped_bones", "build_biped", "build_rigify", "skin_with_capsules"]
