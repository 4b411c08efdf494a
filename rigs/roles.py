"""The canonical bone roles that keypoint lifting drives, grouped by body part, and which of them a rig must have.

A role is a plain string such as ``"upper_arm.L"``. Side suffixes follow Blender's ``.L``/``.R`` convention: ``L`` is
the character's own left (+X when the character faces -Y). The default character's bones are named exactly after
the roles, so ``rigs/maps/default.json`` is the identity map.

Finger joints count from the palm outwards and match OpenPose hand-21 segments (SpeechDrivesTemplates @ 7d2232a,
``pose_definition.md``): ``thumb.01`` is the thumb metacarpal (hand-21 point 1 -> 2), ``thumb.02`` and ``thumb.03``
its two phalanges (2 -> 3, 3 -> 4); for the other fingers ``.01`` is the proximal phalanx (knuckle, e.g. 5 -> 6),
``.02`` the middle and ``.03`` the distal one.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Final

SIDES: Final = ("L", "R")
FINGERS: Final = ("thumb", "index", "middle", "ring", "pinky")
FINGER_JOINTS: Final = ("01", "02", "03")


def _sided(*bases: str) -> tuple[str, ...]:
    """Every base name with each side suffix, left side first: ``("eye",) -> ("eye.L", "eye.R")``."""
    return tuple(f"{base}.{side}" for side in SIDES for base in bases)


def _fingers(side: str) -> tuple[str, ...]:
    return tuple(f"{finger}.{joint}.{side}" for finger in FINGERS for joint in FINGER_JOINTS)


TORSO: Final = ("hips", "spine", "chest")
HEAD: Final = ("neck", "head", "jaw")
FACE: Final = _sided("eye", "eyelid_upper", "eyelid_lower", "brow")
ARM_L: Final = ("shoulder.L", "upper_arm.L", "forearm.L", "hand.L")
ARM_R: Final = ("shoulder.R", "upper_arm.R", "forearm.R", "hand.R")
FINGERS_L: Final = _fingers("L")
FINGERS_R: Final = _fingers("R")

# Body part -> its roles, parents before children within each part.
ROLES_BY_PART: Final = {
    "torso": TORSO,
    "head": HEAD,
    "face": FACE,
    "arm.L": ARM_L,
    "arm.R": ARM_R,
    "fingers.L": FINGERS_L,
    "fingers.R": FINGERS_R,
}
ROLES: Final = tuple(role for roles in ROLES_BY_PART.values() for role in roles)
ROLE_SET: Final = frozenset(ROLES)

# Each entry is satisfied when at least one of its roles is mapped. Lifting needs a torso bone to turn, a head and
# both full arms; everything else (hips, neck, jaw, shoulders, face, fingers) degrades gracefully when absent.
REQUIRED: Final = (
    ("spine", "chest"),
    ("head",),
    ("upper_arm.L",), ("forearm.L",), ("hand.L",),
    ("upper_arm.R",), ("forearm.R",), ("hand.R",),
)
REQUIRED_ROLES: Final = frozenset(role for group in REQUIRED for role in group)
OPTIONAL_ROLES: Final = tuple(role for role in ROLES if role not in REQUIRED_ROLES)


# Rotation axes a rig map may set per group of roles (rigmap "axes"): a group's roles rotate (or, for the brows,
# slide) about/along this local axis of their bone when the lifting drives them positively. The defaults are the
# default character's axes (docs/rigs.md): +X flexes the jaw open, the lids shut and the fingers toward the palm,
# and +Y raises a brow. A key may name one side (``"finger.L"``), which wins over the group, or one role
# (``"thumb.02.R"``), which wins over both (imported rigs whose joints do not share a frame).
AXIS_GROUPS: Final = {"jaw": ("jaw",), "eyelid": ("eyelid_upper",), "brow": ("brow",), "thumb": ("thumb",),
                      "finger": ("index", "middle", "ring", "pinky")}
AXIS_DEFAULTS: Final = {"jaw": "X", "eyelid": "X", "brow": "Y", "thumb": "X", "finger": "X"}
AXES: Final = ("X", "-X", "Y", "-Y", "Z", "-Z")
# How far a fully driven channel moves the rig (a map's optional "amounts"), with its default and allowed range:
# eyelid: the upper lid's rotation at a full closure, in degrees; brow: the brow's slide at a full raise, as a
# fraction of the shoulder width; jaw: a gain on the lifted jaw-opening angle.
AMOUNTS: Final = {"eyelid": (70.0, 0.0, 180.0), "brow": (0.026, 0.0, 0.2), "jaw": (1.0, 0.0, 3.0)}


def axis_group(role: str) -> str | None:
    """The ``AXIS_GROUPS`` key of a role (``"index.02.L" -> "finger"``), or None for roles without one."""
    base = role.split(".", 1)[0]
    return next((group for group, bases in AXIS_GROUPS.items() if base in bases), None)


def part_of(role: str) -> str:
    """The body part (a key of ``ROLES_BY_PART``) a role belongs to; KeyError for an unknown role."""
    for part, roles in ROLES_BY_PART.items():
        if role in roles:
            return part
    raise KeyError(role)


def side_of(role: str) -> str | None:
    """``"L"``, ``"R"`` or None for a role on the midline."""
    suffix = role.rpartition(".")[2]
    return suffix if suffix in SIDES else None


def mirrored(role: str) -> str:
    """The same role on the other side (``"hand.L" -> "hand.R"``); midline roles map to themselves."""
    side = side_of(role)
    if side is None:
        return role
    return f"{role[:-1]}{'R' if side == 'L' else 'L'}"


def missing_required(mapped: Iterable[str]) -> tuple[str, ...]:
    """The unmet requirements for a set of mapped roles, each written as ``"spine or chest"`` or ``"head"``."""
    have = set(mapped)
    return tuple(" or ".join(group) for group in REQUIRED if not have.intersection(group))
