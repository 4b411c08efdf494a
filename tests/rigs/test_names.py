"""rigs/names.py: bone names split into words, number and side, rig prefixes, and role guesses from names."""

import json

import pytest

from rigs.names import Side, guess_roles, split_name, strip_prefix
from tests.conftest import FIXTURES


@pytest.mark.parametrize(("name", "words", "number", "side"), [
    ("mixamorig:LeftHandIndex2", {"index"}, 2, Side.LEFT),
    ("b_r_forearm", {"forearm"}, None, Side.RIGHT),
    ("DEF-upper_arm.L.001", {"upper", "arm"}, 1, Side.LEFT),
    ("Skeleton_arm_joint_R__3_", {"arm"}, 3, Side.RIGHT),
    ("BVH:b_spine3", {"spine"}, 3, Side.MID),
    ("brow.B.L", {"brow", "b"}, None, Side.LEFT),
])
def test_split_name(name, words, number, side):
    """Bone names split into anatomy words, a trailing number and a side, whatever the naming convention."""
    parsed = split_name(name)
    assert (set(parsed.words), parsed.number, parsed.side) == (words, number, side)


def test_strip_prefix_ranks_deform_bones_first():
    """Namespaces and rig prefixes are stripped; DEF- ranks before ORG- and MCH- when both reduce to one name."""
    assert strip_prefix("mixamorig:Hips") == ("Hips", 2)
    assert strip_prefix("DEF-hand.L")[1] < strip_prefix("ORG-hand.L")[1] < strip_prefix("MCH-hand.L")[1]
    assert strip_prefix("hand.L") == ("hand.L", 0)


def test_guess_roles_handles_numbered_finger_chains():
    """GENEA's thumb0-3 drops the leading carpal; Mixamo's Index1-4 drops the trailing tip."""
    genea = json.loads((FIXTURES / "rigs" / "rigs_bones.json").read_text())["genea_geneva_final"]
    guessed = guess_roles([bone["name"] for bone in genea["bones"]])
    assert [guessed[f"thumb.0{j}.L"] for j in (1, 2, 3)] == ["b_l_thumb1", "b_l_thumb2", "b_l_thumb3"]
    mixamo = [f"mixamorig:LeftHandIndex{i}" for i in (1, 2, 3, 4)]
    assert [guess_roles(mixamo)[f"index.0{j}.L"] for j in (1, 2, 3)] == mixamo[:3]
