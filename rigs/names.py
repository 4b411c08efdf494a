"""Bone-name parsing: prefix stripping, side detection and name-pattern guesses of roles for rigs without a map.

Pure helpers. Name conventions handled (seen in the fixture rigs, Rigify, Mixamo and common exporters):
namespaces (``mixamorig:``, ``BVH:``, ``Armature|``), rig prefixes (``DEF-``, ``ORG-``, ``MCH-``, ``mixamorig_`` as
written by importers that replace the colon, ``mixamorigHips`` as written by three.js, 3ds Max Biped's ``Bip01 ``,
Character Creator / iClone's ``CC_Base_``, VRoid's ``J_Bip_C_`` / ``J_Bip_L_``), side as ``.L``/``_L``/``-l``/
``b_l_``/``Left``/``left_``, camelCase (``LeftForeArm``) and numbered chains (``Spine1``, ``b_spine0``,
``f_index.01.L``). Fingers by family:

* 3ds Max Biped: ``Bip01 L Finger0``, ``Finger01``, ``Finger02`` (thumb), ``Finger1``-``Finger4`` with links ``1``,
  ``2``; twist links ``UpperArmTwist``, ``ForeTwist``, ``HoriTwist`` and ``...Nub`` leaves are skipped;
* Mixamo: ``LeftHandThumb1``-``3``, ``LeftHandIndex1``-``3`` (``4`` is the tip);
* Rigify: ``thumb.01.L``, ``f_index.01.L`` (with ``DEF-``/``ORG-``); ``.001`` segments, ``_tweak``, ``palm`` skipped;
* UE mannequin: ``thumb_01_l``, ``index_01_l``; ``index_metacarpal_l``, ``upperarm_twist_01_l`` skipped;
* Character Creator / iClone: ``CC_Base_L_Thumb1``, ``CC_Base_L_Mid1``; ``UpperarmTwist01``, ``ElbowShareBone``
  skipped;
* VRoid / VRM: ``J_Bip_L_Thumb1``, ``J_Bip_L_Little1``; ``leftThumbMetacarpal`` (thumb.01), ``leftIndexProximal``;
  ``J_Sec_`` (spring bones) and ``J_Adj_`` skipped.
"""

from __future__ import annotations

import itertools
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
    (re.compile(r"^Bip0*1[ _]"), 1),  # 3ds Max Biped ("Bip01 L UpperArm", "Bip001 Spine")
    (re.compile(r"^CC_Base_"), 1),  # Character Creator / iClone
    (re.compile(r"^J_Bip_(?:C_)?"), 1),  # VRoid ("J_Bip_C_Hips", "J_Bip_L_UpperArm")
    (re.compile(r"^BVH_"), 2),
    (re.compile(r"^ORG[-_.]"), 3),
    (re.compile(r"^MCH[-_.]"), 4),
)
_TOKEN: Final = re.compile(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+")
_SIDE_WORDS: Final = {"l": Side.LEFT, "left": Side.LEFT, "r": Side.RIGHT, "right": Side.RIGHT}
# Words that carry no anatomy: dropped before matching.
_NOISE: Final = frozenset({"bn", "bone", "jnt", "joint", "skeleton", "bip", "def", "org", "f", "finger", "hand", "j"})
_LEADING_NOISE: Final = frozenset({"b"})  # GENEA's "b_l_arm"; elsewhere "b" means bottom (Rigify "brow.B.L")
# Words that mark helper bones (leaf ends, twist, IK/FK controls): never guessed as a role.
_HELPER: Final = frozenset({
    "end", "tip", "nub", "top", "null", "twist", "roll", "ik", "fk", "pole", "target", "tweak", "master", "parent",
    "helper", "socket", "vis", "ctrl", "ctl", "mch", "meta", "metacarpal", "carpal", "palm", "share", "sec", "adj",
    "corrective", "prop", "weapon",
})
# Finger joints named by anatomy (VRM's humanoid bones, "leftIndexProximal"): their order along the finger. A thumb's
# metacarpal is its first joint (thumb.01, VRM 1.0); other fingers' metacarpals are helpers (UE5).
_JOINT_WORDS: Final = {"metacarpal": 0, "proximal": 1, "intermediate": 2, "distal": 3}
_BIPED_FINGERS: Final = ("thumb", "index", "middle", "ring", "pinky")  # Biped's Finger0 .. Finger4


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
    """A bone name split into lower-case words, its trailing number (None if unnumbered) and its side.

    ``finger`` is set for a finger joint named the Biped way (``Finger12``: finger 1, joint 2) or by anatomy
    (``IndexProximal``): ``(finger, joint order)``.
    """

    words: frozenset[str]
    number: int | None
    side: Side
    helper: bool
    finger: tuple[str, int] | None = None


def _biped_finger(tokens: list[str]) -> tuple[str, int] | None:
    """``[..., "finger", "12"]`` -> ``("index", 2)``: Biped's FingerN (N = 0 thumb .. 4 pinky) and its links."""
    for word, digits in itertools.pairwise(tokens):
        if word == "finger" and digits.isdigit() and len(digits) <= 2 and int(digits[0]) < len(_BIPED_FINGERS):
            return _BIPED_FINGERS[int(digits[0])], int(digits[1:] or 0)
    return None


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
    finger = _biped_finger(tokens)
    anatomy = words & set(_JOINT_WORDS)
    fingers = words & set(_FINGER_WORDS)
    if finger is None and len(anatomy) == 1 and len(fingers) == 1 and len(words) == 2:
        finger = (_FINGER_WORDS[next(iter(fingers))], _JOINT_WORDS[next(iter(anatomy))])
        if finger[1] == 0 and finger[0] != "thumb":
            finger = None  # a finger's metacarpal (UE5 index_metacarpal_l): not a joint the lifting drives
    helper = bool(words & (_HELPER - {"metacarpal"}))
    helper = helper or ("metacarpal" in words and finger != ("thumb", 0))  # a thumb's metacarpal is thumb.01
    return BoneName(frozenset(words), number, side, helper, finger)


# Single-bone roles: the word sets that name them (compared after noise and side words are dropped).
_MID_WORDS: Final = {
    "hips": ({"hips"}, {"hip"}, {"pelvis"}),
    "neck": ({"neck"},),
    "head": ({"head"},),
    "jaw": ({"jaw"}, {"mandible"}, {"jaw", "root"}),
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
_FINGER_WORDS: Final = {"thumb": "thumb", "index": "index", "middle": "middle", "mid": "middle", "ring": "ring",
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
    if chest:  # the chest the clavicles hang from: an upper chest (VRM, VRoid) where there is one
        found["chest"] = max(chest, key=lambda item: ("upper" in item[1].words, -len(item[1].words),
                                                      -_order(item)))[0]
    elif len(chain) >= 2:
        found["chest"] = chain[-1][0]


def _finger_roles(parsed: list[tuple[str, BoneName]], found: dict[str, str]) -> None:
    chains: dict[tuple[str, Side], list[tuple[str, BoneName]]] = defaultdict(list)
    for name, part in parsed:
        if part.side is Side.MID:
            continue
        if part.finger is not None:  # Biped's Finger12 or VRM's IndexProximal: the joint order is in the name
            chains[part.finger[0], part.side].append((name, BoneName(part.words, part.finger[1], part.side,
                                                                     part.helper, part.finger)))
        elif len(part.words) == 1 and next(iter(part.words)) in _FINGER_WORDS:
            chains[_FINGER_WORDS[next(iter(part.words))], part.side].append((name, part))
    for (finger, side), bones in chains.items():
        bones.sort(key=_order)
        if bones and bones[0][1].finger is not None:
            bones = bones[:len(FINGER_JOINTS)]  # counted from the first joint already (0: Biped, VRM metacarpal)
            for joint, (name, _) in zip(FINGER_JOINTS, bones, strict=False):
                found[f"{finger}.{joint}{side.suffix}"] = name
            continue
        if len(bones) > len(FINGER_JOINTS):
            # Numbered from 0 (b_l_thumb0): the extra leading bone is a carpal; from 1 (Mixamo ...Index4): the
            # extra trailing bone is the fingertip leaf.
            first = bones[0][1].number
            bones = bones[-len(FINGER_JOINTS):] if first == 0 else bones[:len(FINGER_JOINTS)]
        for joint, (name, _) in zip(FINGER_JOINTS, bones, strict=False):
            found[f"{finger}.{joint}{side.suffix}"] = name


def guess_roles(bone_names: Iterable[str]) -> dict[str, str]:
    """Role -> bone guessed from name patterns alone; each bone is used for at most one role."""
    everything = [(name, split_name(name)) for name in bone_names]
    parsed = [(name, part) for name, part in everything if not part.helper]
    found: dict[str, str] = {}
    _torso_roles(parsed, found)
    _single_roles(parsed, found)
    _finger_roles(parsed, found)
    if "neck" not in found:  # Character Creator's neck is a pair of "NeckTwist" links: the lower one is the neck
        _pick(found, "neck", [(n, p) for n, p in everything if p.side is Side.MID and p.words == {"neck", "twist"}])
    used: set[str] = set()
    unique: dict[str, str] = {}
    for role, bone in found.items():
        if bone not in used:
            unique[role] = bone
            used.add(bone)
    return unique

