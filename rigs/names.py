"""Bone-name parsing: prefix stripping, side detection and name-pattern guesses of roles for rigs without a map.

Pure helpers. Name conventions handled (seen in the fixture rigs, Rigify, Mixamo and common exporters):
namespaces (``mixamorig:``, ``BVH:``, ``Armature|``), rig prefixes (``DEF-``, ``ORG-``, ``MCH-``, ``mixamorig_`` as
written by importers that replace the colon, ``mixamorigHips`` as written by three.js), side as ``.L``/``_L``/``-l``/
``b_l_``/``Left``/``left_``, camelCase (``LeftForeArm``) and numbered chains (``Spine1``, ``b_spine0``,
``f_index.01.L``).
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum
from typing import Final

from .roles import FINGER_JOINTS


class Side(IntEnum):
    """Which side of the body a bone name says it is on (the character's own left/right)."""

    MID = 0
    LEFT = 1
    RIGHT = 2

    @property
    def suffix(self) -> str:
        return {Side.MID: "", Side.LEFT: ".L", Side.RIGHT: ".R"}[self]


_NAMESPACE: Final = re.compile(r"^[^:|]*[:|]")
# Rank of each rig prefix when several bones reduce to the same key: deform bones first, mechanism bones last.
_PREFIXES: Final = (
    (re.compile(r"^mixamorig\d*_?", re.IGNORECASE), 1),  # also three.js's "mixamorigHips" (colon dropped)
    (re.compile(r"^DEF[-_.]"), 1),
    (re.compile(r"^BVH_"), 2),
    (re.compile(r"^ORG[-_.]"), 3),
    (re.compile(r"^MCH[-_.]"), 4),
)
_TOKEN: Final = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+")
_SIDE_WORDS: Final = {"l": Side.LEFT, "left": Side.LEFT, "r": Side.RIGHT, "right": Side.RIGHT}
# Words that carry no anatomy: dropped before matching.
_NOISE: Final = frozenset({"bn", "bone", "jnt", "joint", "skeleton", "bip", "def", "org", "f", "finger", "hand"})
_LEADING_NOISE: Final = frozenset({"b"})  # GENEA's "b_l_arm"; elsewhere "b" means bottom (Rigify "brow.B.L")
# Words that mark helper bones (leaf ends, twist, IK/FK controls): never guessed as a role.
_HELPER: Final = frozenset({
    "end", "tip", "nub", "top", "null", "twist", "roll", "ik", "fk", "pole", "target", "tweak", "master", "parent",
    "helper", "socket", "vis", "ctrl", "ctl", "mch", "meta", "metacarpal", "carpal", "palm",
})


def strip_prefix(name: str) -> tuple[str, int]:
    """The name without namespaces and rig prefixes, and the rank of what was stripped (0: nothing)."""
    rank = 0
    while True:
        stripped = _NAMESPACE.sub("", name, count=1)
        if stripped != name and stripped:
            name, rank = stripped, max(rank, 2)
            continue
        for pattern, prefix_rank in _PREFIXES:
            stripped = pattern.sub("", name, count=1)
            if stripped != name and stripped:
                name, rank = stripped, max(rank, prefix_rank)
                break
        else:
            return name, rank


def match_key(name: str) -> str:
    """The tolerant comparison key of a bone name: prefixes stripped, case folded."""
    return strip_prefix(name)[0].casefold()


@dataclass(frozen=True)
class BoneName:
    """A bone name split into lower-case words, its trailing number (None if unnumbered) and its side."""

    words: frozenset[str]
    number: int | None
    side: Side
    helper: bool


def split_name(name: str) -> BoneName:
    """Parse one bone name: ``"mixamorig:LeftHandIndex2" -> words {"index"}, number 2, LEFT``."""
    tokens = [token.lower() for token in _TOKEN.findall(strip_prefix(name)[0])]
    side, words, number = Side.MID, set(), None
    if tokens and tokens[0] in _LEADING_NOISE:
        tokens = tokens[1:]
    for token in tokens:
        if token.isdigit():
            number = int(token)
        elif token in _SIDE_WORDS and side is Side.MID:
            side = _SIDE_WORDS[token]
        elif token not in _NOISE:
            words.add(token)
    helper = bool(words & _HELPER)
    return BoneName(frozenset(words), number, side, helper)


# Single-bone roles: the word sets that name them (compared after noise and side words are dropped).
_MID_WORDS: Final = {
    "hips": ({"hips"}, {"hip"}, {"pelvis"}),
    "neck": ({"neck"},),
    "head": ({"head"},),
    "jaw": ({"jaw"}, {"mandible"}),
}
_SIDED_WORDS: Final = {
    "eye": ({"eye"}, {"eyeball"}),
    "eyelid_upper": ({"eyelid", "upper"}, {"lid", "upper"}, {"eyelid", "up"}, {"lid", "up"}),
    "eyelid_lower": ({"eyelid", "lower"}, {"lid", "lower"}, {"eyelid", "low"}, {"lid", "low"}),
    "brow": ({"brow"}, {"eyebrow"}),
    "shoulder": ({"shoulder"}, {"clavicle"}, {"collar"}, {"collarbone"}, {"clav"}),
    "upper_arm": ({"upper", "arm"}, {"upperarm"}, {"arm"}, {"humerus"}),
    "forearm": ({"forearm"}, {"fore", "arm"}, {"lower", "arm"}, {"lowerarm"}, {"elbow"}),
    "hand": ({"wrist"},),  # "hand" itself is a noise word (LeftHandIndex1): an empty word set is matched below
}
# Torso chain words, lowest first: the lowest candidate is the spine, the highest the chest (unless named).
_SPINE_RANK: Final = {"abdomen": 0, "waist": 0, "lumbar": 0, "spine": 1, "torso": 2, "back": 2}
_CHEST_WORDS: Final = ({"chest"}, {"thorax"}, {"ribcage"}, {"upper", "chest"})
_FINGER_WORDS: Final = {"thumb": "thumb", "index": "index", "middle": "middle", "ring": "ring",
                        "pinky": "pinky", "pinkie": "pinky", "little": "pinky", "small": "pinky"}


def _order(item: tuple[str, BoneName]) -> int:
    """Chain order of a candidate: unnumbered first (``Index.L`` before ``Index2.L``), then by number."""
    return item[1].number if item[1].number is not None else -1


def _pick(found: dict[str, str], role: str, candidates: list[tuple[str, BoneName]]) -> None:
    if candidates and role not in found:
        found[role] = min(candidates, key=_order)[0]


def _single_roles(parsed: list[tuple[str, BoneName]], found: dict[str, str]) -> None:
    for role, word_sets in _MID_WORDS.items():
        _pick(found, role, [(n, p) for n, p in parsed if p.side is Side.MID and p.words in word_sets])
    for base, word_sets in _SIDED_WORDS.items():
        for side in (Side.LEFT, Side.RIGHT):
            hits = [(n, p) for n, p in parsed if p.side is side and (p.words in word_sets)]
            if base == "hand":  # "LeftHand" leaves no words once "hand" (noise) is dropped
                hits += [(n, p) for n, p in parsed if p.side is side and not p.words and "hand" in n.lower()]
            _pick(found, f"{base}{side.suffix}", hits)


def _torso_roles(parsed: list[tuple[str, BoneName]], found: dict[str, str]) -> None:
    mid = [(n, p) for n, p in parsed if p.side is Side.MID]
    chain = sorted(((n, p) for n, p in mid if len(p.words) == 1 and next(iter(p.words)) in _SPINE_RANK),
                   key=lambda item: (_SPINE_RANK[next(iter(item[1].words))], _order(item)))
    chest = [(n, p) for n, p in mid if p.words in _CHEST_WORDS]
    if chain:
        found["spine"] = chain[0][0]
    if chest:
        found["chest"] = min(chest, key=lambda item: (len(item[1].words), _order(item)))[0]
    elif len(chain) >= 2:
        found["chest"] = chain[-1][0]


def _finger_roles(parsed: list[tuple[str, BoneName]], found: dict[str, str]) -> None:
    chains: dict[tuple[str, Side], list[tuple[str, BoneName]]] = defaultdict(list)
    for name, part in parsed:
        if part.side is not Side.MID and len(part.words) == 1 and next(iter(part.words)) in _FINGER_WORDS:
            chains[_FINGER_WORDS[next(iter(part.words))], part.side].append((name, part))
    for (finger, side), bones in chains.items():
        bones.sort(key=_order)
        if len(bones) > len(FINGER_JOINTS):
            # Numbered from 0 (b_l_thumb0): the extra leading bone is a carpal; from 1 (Mixamo ...Index4): the
            # extra trailing bone is the fingertip leaf.
            first = bones[0][1].number
            bones = bones[-len(FINGER_JOINTS):] if first == 0 else bones[:len(FINGER_JOINTS)]
        for joint, (name, _) in zip(FINGER_JOINTS, bones, strict=False):
            found[f"{finger}.{joint}{side.suffix}"] = name


def guess_roles(bone_names: Iterable[str]) -> dict[str, str]:
    """Role -> bone guessed from name patterns alone; each bone is used for at most one role."""
    parsed = [(name, split_name(name)) for name in bone_names]
    parsed = [(name, part) for name, part in parsed if not part.helper]
    found: dict[str, str] = {}
    _torso_roles(parsed, found)
    _single_roles(parsed, found)
    _finger_roles(parsed, found)
    used: set[str] = set()
    unique: dict[str, str] = {}
    for role, bone in found.items():
        if bone not in used:
            unique[role] = bone
            used.add(bone)
    return unique

