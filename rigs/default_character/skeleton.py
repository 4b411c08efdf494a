"""The default character's skeleton as plain data: bone heads, tails and roll targets, in metres (pure Python).

Conventions (docs/rigs.md): Z up, the character faces -Y, its left is +X, feet on Z = 0, height 1.75 m. Rest pose is
an A-pose: upper arms 45 degrees below horizontal, elbows, wrists and fingers straight, palms facing down and in
(towards the thighs), thumbs forward. Every bone's local Y runs head -> tail (Blender's rule) and its local Z points
to the side the joint flexes towards, so a positive rotation about local X flexes: bends the spine/neck/head
forward, raises the arm forward, bends the elbow, flexes the wrist and curls the fingers towards the palm, opens the
jaw and closes the eyelid (an eye looks up). Brows raise by moving along their local Y.

Proportions follow common anthropometric ratios of body height H (upper arm 0.17 H, forearm 0.15 H, hand 0.11 H,
shoulder height 0.81 H, eye height 0.93 H), rounded to the centimetre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

Vec = tuple[float, float, float]

HEIGHT: Final = 1.75
ARM_ANGLE_DEG: Final = 45.0  # A-pose: upper arm below horizontal

# Blender bone collections (4.0+) / armature layer index (3.x) per group of bones.
COLLECTIONS: Final = ("Torso", "Arms", "Fingers", "Face", "Legs")


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a: Vec, s: float) -> Vec:
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a: Vec) -> Vec:
    length = math.sqrt(dot(a, a))
    return scale(a, 1.0 / length)


def mirror(a: Vec) -> Vec:
    """Reflect through the YZ plane: left side -> right side."""
    return (-a[0], a[1], a[2])


@dataclass(frozen=True)
class BoneSpec:
    """One bone: where it lies, its parent, whether its head sits on the parent's tail, and its local Z target."""

    name: str
    parent: str | None
    head: Vec
    tail: Vec
    z_axis: Vec  # roll: the bone's local Z is this vector made perpendicular to the bone
    collection: str
    connected: bool = False

    @property
    def length(self) -> float:
        return math.sqrt(dot(sub(self.tail, self.head), sub(self.tail, self.head)))

    def mirrored(self) -> BoneSpec:
        """The same bone on the right side (names ``.L`` -> ``.R``)."""
        def flip(name: str | None) -> str | None:
            return name[:-2] + ".R" if name and name.endswith(".L") else name

        return BoneSpec(flip(self.name) or self.name, flip(self.parent), mirror(self.head), mirror(self.tail),
                        mirror(self.z_axis), self.collection, self.connected)


FORWARD: Final = (0.0, -1.0, 0.0)
BACK: Final = (0.0, 1.0, 0.0)
UP: Final = (0.0, 0.0, 1.0)
DOWN: Final = (0.0, 0.0, -1.0)

SHOULDER_JOINT: Final = (0.175, 0.005, 1.42)  # left glenohumeral joint
UPPER_ARM: Final = 0.30
FOREARM: Final = 0.26
HAND: Final = 0.09  # wrist -> middle knuckle

# Fingers in the hand's own frame (x: wrist -> knuckles, y: towards the pinky, z: back of the hand; palm faces -z):
# knuckle position relative to the wrist, splay (degrees, + towards the pinky) and the three segment lengths.
FINGER_LAYOUT: Final = {
    "index": ((0.086, -0.027, 0.0), -4.0, (0.040, 0.024, 0.020)),
    "middle": ((0.090, -0.008, 0.0), 0.0, (0.044, 0.028, 0.021)),
    "ring": ((0.084, 0.011, -0.002), 4.0, (0.041, 0.026, 0.020)),
    "pinky": ((0.074, 0.028, -0.005), 9.0, (0.032, 0.019, 0.018)),
}
THUMB_BASE: Final = (0.022, -0.021, -0.012)
THUMB_SEGMENTS: Final = (((0.75, -0.55, -0.30), 0.042), ((0.85, -0.45, -0.20), 0.032), ((0.90, -0.40, -0.15), 0.026))
THUMB_CURL: Final = (0.0, 0.7, -0.7)  # flexion: across the palm and towards it


def arm_frame() -> tuple[Vec, Vec, Vec]:
    """World directions of the left arm's frame: along the arm, towards the pinky (+Y), out of the back of the hand."""
    angle = math.radians(ARM_ANGLE_DEG)
    along = (math.cos(angle), 0.0, -math.sin(angle))
    return along, BACK, norm(cross(along, BACK))


def _to_world(origin: Vec, local: Vec) -> Vec:
    along, pinky, back = arm_frame()
    return add(origin, add(add(scale(along, local[0]), scale(pinky, local[1])), scale(back, local[2])))


def _torso() -> list[BoneSpec]:
    return [
        BoneSpec("hips", None, (0.0, 0.0, 0.96), (0.0, 0.0, 1.06), FORWARD, "Torso"),
        BoneSpec("spine", "hips", (0.0, 0.0, 1.06), (0.0, 0.0, 1.22), FORWARD, "Torso", connected=True),
        BoneSpec("chest", "spine", (0.0, 0.0, 1.22), (0.0, 0.0, 1.44), FORWARD, "Torso", connected=True),
        BoneSpec("neck", "chest", (0.0, 0.0, 1.44), (0.0, -0.005, 1.56), FORWARD, "Torso", connected=True),
        BoneSpec("head", "neck", (0.0, -0.005, 1.56), (0.0, -0.005, 1.75), FORWARD, "Torso", connected=True),
    ]


def _face_left() -> list[BoneSpec]:
    eye = (0.032, -0.085, 1.635)
    return [
        BoneSpec("eye.L", "head", eye, add(eye, (0.0, -0.02, 0.0)), UP, "Face"),
        BoneSpec("eyelid_upper.L", "head", eye, add(eye, (0.0, -0.018, 0.0)), DOWN, "Face"),
        BoneSpec("brow.L", "head", (0.034, -0.094, 1.655), (0.034, -0.094, 1.67), FORWARD, "Face"),
    ]


def _arm_left() -> list[BoneSpec]:
    along, _, back = arm_frame()
    palm = scale(back, -1.0)
    elbow = add(SHOULDER_JOINT, scale(along, UPPER_ARM))
    wrist = add(elbow, scale(along, FOREARM))
    bones = [
        BoneSpec("shoulder.L", "chest", (0.02, -0.02, 1.41), SHOULDER_JOINT, FORWARD, "Arms"),
        BoneSpec("upper_arm.L", "shoulder.L", SHOULDER_JOINT, elbow, FORWARD, "Arms"),
        BoneSpec("forearm.L", "upper_arm.L", elbow, wrist, FORWARD, "Arms", connected=True),
        BoneSpec("hand.L", "forearm.L", wrist, add(wrist, scale(along, HAND)), palm, "Arms", connected=True),
    ]
    for finger, (knuckle, splay, lengths) in FINGER_LAYOUT.items():
        angle = math.radians(splay)
        direction = (math.cos(angle), math.sin(angle), 0.0)
        joint, parent = knuckle, "hand.L"
        for number, length in enumerate(lengths, 1):
            nxt = add(joint, scale(direction, length))
            name = f"{finger}.0{number}.L"
            bones.append(BoneSpec(name, parent, _to_world(wrist, joint), _to_world(wrist, nxt), palm, "Fingers",
                                  connected=number > 1))
            joint, parent = nxt, name
    joint, parent = THUMB_BASE, "hand.L"
    curl = sub(_to_world(wrist, THUMB_CURL), wrist)
    for number, (direction, length) in enumerate(THUMB_SEGMENTS, 1):
        nxt = add(joint, scale(norm(direction), length))
        name = f"thumb.0{number}.L"
        bones.append(BoneSpec(name, parent, _to_world(wrist, joint), _to_world(wrist, nxt), curl, "Fingers",
                              connected=number > 1))
        joint, parent = nxt, name
    return bones


def _leg_left() -> list[BoneSpec]:
    hip, knee, ankle = (0.09, 0.0, 0.93), (0.095, -0.01, 0.50), (0.095, 0.015, 0.09)
    return [
        BoneSpec("thigh.L", "hips", hip, knee, FORWARD, "Legs"),
        BoneSpec("shin.L", "thigh.L", knee, ankle, BACK, "Legs", connected=True),
        BoneSpec("foot.L", "shin.L", ankle, (0.10, -0.12, 0.025), UP, "Legs", connected=True),
    ]


def skeleton() -> tuple[BoneSpec, ...]:
    """Every bone of the default character, parents before children; right-side bones mirror the left ones."""
    jaw = BoneSpec("jaw", "head", (0.0, -0.005, 1.595), (0.0, -0.085, 1.535), DOWN, "Face")
    bones = [*_torso(), jaw]
    for group in (_face_left(), _arm_left(), _leg_left()):
        bones += group + [bone.mirrored() for bone in group]
    return tuple(bones)


def bones_by_name() -> dict[str, BoneSpec]:
    return {bone.name: bone for bone in skeleton()}
