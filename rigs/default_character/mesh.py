"""The default character's body mesh as plain data: lofted tubes and ellipsoids with per-bone skin weights.

Pure Python, no bpy: ``body()`` returns vertices, faces, a material index per face and, for every vertex, its bone
weights (summing to 1). The pieces are closed shells that overlap at the joints (a mannequin), so no boolean
operations are needed and the result is identical in every Blender version. Each piece names its candidate bones;
a vertex's weights fall off with its distance to each candidate's segment (inverse eighth power, distance past a
bone's end counted double, at most three bones per vertex), which blends across a short zone at each joint and
keeps mid-segment vertices rigid.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final

from .skeleton import BoneSpec, Vec, add, arm_frame, bones_by_name, cross, dot, mirror, norm, scale, sub

# Material name -> viewport colour (RGBA).
MATERIALS: Final = {
    "SDT_Skin": (0.80, 0.60, 0.48, 1.0),
    "SDT_Shirt": (0.22, 0.36, 0.55, 1.0),
    "SDT_Trousers": (0.18, 0.18, 0.22, 1.0),
    "SDT_Shoe": (0.10, 0.07, 0.05, 1.0),
    "SDT_Eye": (0.05, 0.05, 0.06, 1.0),
    "SDT_Brow": (0.20, 0.13, 0.08, 1.0),
    "SDT_Mouth": (0.35, 0.08, 0.08, 1.0),
}
SKIN, SHIRT, TROUSERS, SHOE, EYE, BROW, MOUTH = range(len(MATERIALS))
WEIGHT_POWER: Final = 8
MAX_INFLUENCES: Final = 3
MIN_WEIGHT: Final = 0.02
# Distance beyond a bone's ends counts this many times over: blends stay within a short zone around each joint
# instead of spreading along thick parts (torso) into the next bone.
AXIAL_PENALTY: Final = 2.0


@dataclass
class MeshData:
    """A growing triangle/quad mesh; ``weights[i]`` maps bone name -> weight for vertex i."""

    verts: list[Vec] = field(default_factory=list)
    faces: list[tuple[int, ...]] = field(default_factory=list)
    materials: list[int] = field(default_factory=list)
    weights: list[dict[str, float]] = field(default_factory=list)

    def add_part(self, verts: Sequence[Vec], faces: Sequence[tuple[int, ...]], material: int,
                 bones: Sequence[BoneSpec]) -> None:
        """Append one closed piece, weighting its vertices to the given candidate bones."""
        base = len(self.verts)
        self.verts.extend(verts)
        self.faces.extend(tuple(base + i for i in face) for face in faces)
        self.materials.extend([material] * len(faces))
        self.weights.extend(_weights(v, bones) for v in verts)


def _segment_distance(p: Vec, bone: BoneSpec) -> float:
    """Distance from a point to a bone's segment, with the part beyond either end weighted by AXIAL_PENALTY."""
    axis = sub(bone.tail, bone.head)
    t = dot(sub(p, bone.head), axis) / dot(axis, axis)
    radial = sub(p, add(bone.head, scale(axis, t)))
    beyond = max(0.0, -t, t - 1.0) * bone.length * AXIAL_PENALTY
    return math.sqrt(dot(radial, radial) + beyond * beyond)


def _weights(p: Vec, bones: Sequence[BoneSpec]) -> dict[str, float]:
    if len(bones) == 1:
        return {bones[0].name: 1.0}
    raw = sorted(((1.0 / (_segment_distance(p, b) + 1e-4) ** WEIGHT_POWER, b.name) for b in bones), reverse=True)
    raw = raw[:MAX_INFLUENCES]
    total = sum(w for w, _ in raw)
    kept = [(w / total, name) for w, name in raw if w / total >= MIN_WEIGHT]
    total = sum(w for w, _ in kept)
    return {name: round(w / total, 6) for w, name in kept}


def _frame(tangent: Vec, ref: Vec) -> tuple[Vec, Vec]:
    u = norm(sub(ref, scale(tangent, dot(ref, tangent))))
    return u, cross(tangent, u)


def tube(path: Sequence[tuple[Vec, float, float]], ref: Vec, segments: int = 16,
         boxiness: float = 1.0) -> tuple[list[Vec], list[tuple[int, ...]]]:
    """A closed tube through ``(centre, radius_u, radius_v)`` samples; ``ref`` orients radius_u (cross-section
    axis u is ``ref`` made perpendicular to the path). ``boxiness`` > 1 squares the cross-section (a palm)."""
    verts: list[Vec] = []
    faces: list[tuple[int, ...]] = []
    centres = [p for p, _, _ in path]
    for k, (centre, ru, rv) in enumerate(path):
        before, after = centres[max(k - 1, 0)], centres[min(k + 1, len(path) - 1)]
        u, v = _frame(norm(sub(after, before)), ref)
        for i in range(segments):
            a = 2.0 * math.pi * i / segments
            c, s = math.cos(a), math.sin(a)
            c, s = math.copysign(abs(c) ** (1 / boxiness), c), math.copysign(abs(s) ** (1 / boxiness), s)
            verts.append(add(centre, add(scale(u, ru * c), scale(v, rv * s))))
    for k in range(len(path) - 1):
        for i in range(segments):
            j = (i + 1) % segments
            faces.append((k * segments + i, k * segments + j, (k + 1) * segments + j, (k + 1) * segments + i))
    for k, centre in ((0, centres[0]), (len(path) - 1, centres[-1])):
        verts.append(centre)
        pole = len(verts) - 1
        ring = [k * segments + i for i in range(segments)]
        faces.extend((pole, ring[(i + 1) % segments], ring[i]) if k == 0 else (pole, ring[i], ring[(i + 1) % segments])
                     for i in range(segments))
    return verts, faces


def ellipsoid(centre: Vec, radii: Vec, axes: tuple[Vec, Vec, Vec] = ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
              segments: int = 16, rings: int = 10, top_only: bool = False) -> tuple[list[Vec], list[tuple[int, ...]]]:
    """A UV ellipsoid (or its upper half along ``axes[2]``, left open, for eyelids) around ``centre``."""
    start = rings // 2 if top_only else 0
    verts: list[Vec] = [add(centre, scale(axes[2], radii[2]))]
    for r in range(1, rings - start + (1 if top_only else 0)):
        polar = math.pi * r / rings
        for i in range(segments):
            a = 2.0 * math.pi * i / segments
            local = (math.sin(polar) * math.cos(a), math.sin(polar) * math.sin(a), math.cos(polar))
            offset = add(add(scale(axes[0], local[0] * radii[0]), scale(axes[1], local[1] * radii[1])),
                         scale(axes[2], local[2] * radii[2]))
            verts.append(add(centre, offset))
    n_rings = (len(verts) - 1) // segments
    faces: list[tuple[int, ...]] = [(0, 1 + i, 1 + (i + 1) % segments) for i in range(segments)]
    for r in range(n_rings - 1):
        for i in range(segments):
            j = (i + 1) % segments
            a, b = 1 + r * segments, 1 + (r + 1) * segments
            faces.append((a + i, b + i, b + j, a + j))
    if not top_only:
        verts.append(add(centre, scale(axes[2], -radii[2])))
        last = 1 + (n_rings - 1) * segments
        faces.extend((len(verts) - 1, last + (i + 1) % segments, last + i) for i in range(segments))
    return verts, faces


def _mirrored(verts: list[Vec], faces: list[tuple[int, ...]]) -> tuple[list[Vec], list[tuple[int, ...]]]:
    return [mirror(v) for v in verts], [tuple(reversed(f)) for f in faces]


# ---- the pieces --------------------------------------------------------------------------------------------------
Part = tuple[list[Vec], list[tuple[int, ...]], int, tuple[str, ...]]

# (z, half-width, half-depth, y of the centre) of the pelvis (trousers) and the torso (shirt).
PELVIS_PATH: Final = ((0.83, 0.06, 0.05, 0.01), (0.86, 0.14, 0.09, 0.01), (0.91, 0.165, 0.105, 0.012),
                 (0.97, 0.17, 0.108, 0.012), (1.03, 0.157, 0.101, 0.006), (1.05, 0.12, 0.08, 0.005))
TORSO_PATH: Final = ((0.99, 0.13, 0.085, 0.005), (1.01, 0.152, 0.099, 0.005), (1.09, 0.138, 0.092, 0.0),
                (1.15, 0.143, 0.097, -0.002), (1.21, 0.152, 0.106, -0.006), (1.27, 0.16, 0.114, -0.01),
                (1.33, 0.166, 0.118, -0.01), (1.38, 0.17, 0.112, -0.006), (1.42, 0.165, 0.098, -0.002),
                (1.45, 0.13, 0.075, 0.0), (1.47, 0.07, 0.055, 0.0))
# (distance from the shoulder joint along the arm, thickness radius, width radius).
SLEEVE_PATH: Final = ((-0.05, 0.03, 0.03), (-0.03, 0.05, 0.055), (0.02, 0.056, 0.058), (0.10, 0.052, 0.053),
                 (0.16, 0.05, 0.051), (0.17, 0.044, 0.045))
ARM_PATH: Final = ((0.10, 0.044, 0.044), (0.16, 0.042, 0.042), (0.22, 0.040, 0.041), (0.28, 0.036, 0.037),
              (0.30, 0.035, 0.036), (0.33, 0.036, 0.040), (0.40, 0.033, 0.038), (0.48, 0.025, 0.032),
              (0.55, 0.019, 0.027), (0.575, 0.018, 0.026))
# (distance from the wrist, thickness radius, width radius) of the palm.
PALM_PATH: Final = ((-0.01, 0.016, 0.026), (0.01, 0.017, 0.031), (0.04, 0.016, 0.038), (0.07, 0.014, 0.042),
               (0.09, 0.012, 0.041), (0.10, 0.009, 0.034))
FINGER_RADIUS: Final = {"thumb": 0.012, "index": 0.0092, "middle": 0.0095, "ring": 0.0088, "pinky": 0.0076}
# (x, y, z, radius) down the left trouser leg, and (x, y, z, half-width, half-height) along the left shoe.
LEG_PATH: Final = ((0.09, 0.0, 0.98, 0.085), (0.092, 0.0, 0.88, 0.082), (0.094, -0.005, 0.72, 0.068),
              (0.095, -0.01, 0.55, 0.052), (0.095, -0.01, 0.50, 0.05), (0.095, 0.0, 0.40, 0.052),
              (0.095, 0.01, 0.22, 0.04), (0.095, 0.015, 0.10, 0.034), (0.095, 0.015, 0.075, 0.03))
SHOE_PATH: Final = ((0.095, 0.055, 0.045, 0.03, 0.028), (0.095, 0.03, 0.05, 0.04, 0.045),
               (0.097, -0.04, 0.037, 0.045, 0.034), (0.10, -0.11, 0.026, 0.042, 0.023),
               (0.10, -0.15, 0.022, 0.03, 0.016))


def _head_parts() -> tuple[list[Part], list[Part]]:
    """The midline pieces (neck, cranium, jaw, nose) and the left-side ones (ear, eye, eyelid, brow)."""
    bones = bones_by_name()
    eye = bones["eye.L"].head
    lid_up = norm((0.0, 0.6, 0.8))
    lid_axes = ((1.0, 0.0, 0.0), cross(lid_up, (1.0, 0.0, 0.0)), lid_up)
    neck_path = [((0.0, 0.005, 1.41), 0.05, 0.054), ((0.0, 0.0, 1.50), 0.05, 0.054), ((0.0, -0.01, 1.60), 0.048, 0.05)]
    neck = tube(neck_path, (1.0, 0.0, 0.0), segments=16)
    mid: list[Part] = [
        (*neck, SKIN, ("chest", "neck", "head")),
        (*ellipsoid((0.0, -0.005, 1.648), (0.078, 0.097, 0.105), segments=24, rings=16), SKIN, ("head",)),
        (*ellipsoid((0.0, -0.048, 1.553), (0.05, 0.047, 0.03), segments=20, rings=10), SKIN, ("jaw",)),
        (*ellipsoid((0.0, -0.06, 1.567), (0.03, 0.03, 0.01), segments=12, rings=6), MOUTH, ("head",)),
        (*ellipsoid((0.0, -0.10, 1.612), (0.011, 0.014, 0.019), segments=10, rings=6), SKIN, ("head",)),
    ]
    left: list[Part] = [
        (*ellipsoid((0.077, 0.0, 1.632), (0.012, 0.022, 0.03), segments=10, rings=6), SKIN, ("head",)),
        (*ellipsoid(eye, (0.0125,) * 3, segments=12, rings=8), EYE, ("eye.L",)),
        (*ellipsoid(eye, (0.0135,) * 3, lid_axes, segments=12, rings=8, top_only=True), SKIN, ("eyelid_upper.L",)),
        (*ellipsoid(bones["brow.L"].head, (0.018, 0.004, 0.004), segments=10, rings=6), BROW, ("brow.L",)),
    ]
    return mid, left


def _arm_parts() -> list[Part]:
    bones = bones_by_name()
    along, _, back = arm_frame()
    shoulder, wrist = bones["upper_arm.L"].head, bones["hand.L"].head

    def on_arm(origin: Vec, profile: Sequence[tuple[float, float, float]]) -> list[tuple[Vec, float, float]]:
        return [(add(origin, scale(along, x)), thick, width) for x, thick, width in profile]

    parts: list[Part] = [
        (*tube(on_arm(shoulder, SLEEVE_PATH), back), SHIRT, ("chest", "shoulder.L", "upper_arm.L")),
        (*tube(on_arm(shoulder, ARM_PATH), back), SKIN, ("upper_arm.L", "forearm.L", "hand.L")),
        (*tube(on_arm(wrist, PALM_PATH), back, boxiness=1.8), SKIN,
         ("forearm.L", "hand.L", "thumb.01.L", "index.01.L", "middle.01.L", "ring.01.L", "pinky.01.L")),
    ]
    for finger, r in FINGER_RADIUS.items():
        chain = [bones[f"{finger}.0{i}.L"] for i in (1, 2, 3)]
        start, tip = chain[0].head, chain[-1].tail
        first, last = norm(sub(chain[0].tail, start)), norm(sub(tip, chain[-1].head))
        base = 1.4 if finger == "thumb" else 1.0  # the thumb's metacarpal sits in the ball of the thumb
        path = [(sub(start, scale(first, 0.012)), r * 0.95 * base), (start, r * base), (chain[1].head, r * 0.93),
                (chain[2].head, r * 0.87), (sub(tip, scale(last, 0.004)), r * 0.8), (tip, r * 0.45)]
        names = ("hand.L", *(bone.name for bone in chain))
        parts.append((*tube([(p, rad, rad) for p, rad in path], back, segments=10), SKIN, names))
    return parts


def _leg_parts() -> list[Part]:
    leg = tube([((x, y, z), r, r) for x, y, z, r in LEG_PATH], (1.0, 0.0, 0.0), segments=16)
    shoe = tube([((x, y, z), w, h) for x, y, z, w, h in SHOE_PATH], (1.0, 0.0, 0.0), segments=14, boxiness=1.4)
    return [(*leg, TROUSERS, ("hips", "thigh.L", "shin.L", "foot.L")), (*shoe, SHOE, ("shin.L", "foot.L"))]


def _torso_parts() -> list[Part]:
    pelvis = tube([((0.0, y, z), hw, hd) for z, hw, hd, y in PELVIS_PATH], (1.0, 0.0, 0.0), segments=24)
    torso = tube([((0.0, y, z), hw, hd) for z, hw, hd, y in TORSO_PATH], (1.0, 0.0, 0.0), segments=24)
    return [(*pelvis, TROUSERS, ("hips", "spine", "thigh.L", "thigh.R")),
            (*torso, SHIRT, ("hips", "spine", "chest"))]


def _right(name: str) -> str:
    return name[:-2] + ".R" if name.endswith(".L") else name


def body() -> MeshData:
    """The whole body: torso, head, both arms with hands and fingers, both legs; the right side mirrors the left."""
    bones = bones_by_name()
    mesh = MeshData()
    mid_head, left_head = _head_parts()
    for verts, faces, material, names in _torso_parts() + mid_head:
        mesh.add_part(verts, faces, material, [bones[n] for n in names])
    for verts, faces, material, names in left_head + _arm_parts() + _leg_parts():
        mesh.add_part(verts, faces, material, [bones[n] for n in names])
        mirrored_verts, mirrored_faces = _mirrored(verts, faces)
        mesh.add_part(mirrored_verts, mirrored_faces, material, [bones[_right(n)] for n in names])
    return mesh
