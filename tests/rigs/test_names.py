"""rigs/names.py: bone names split into words, number and side, rig prefixes, and role guesses from names; and
the naming of the common rig families without a map of their own: fingers, twist bones, trunk and neck.

The name lists follow each family's published convention (3ds Max Biped, Character Creator / iClone, the Unreal
mannequins, VRoid Studio, the VRM humanoid, Mixamo); detection must map all 30 finger joints where the family
has them, never a twist or helper bone, and the arm, trunk and neck bones the lifting drives.
"""

import json

import pytest

from rigs.names import Side, guess_roles, split_name, strip_prefix
from rigs.rigmap import HEURISTIC, detect_map
from rigs.roles import FINGER_JOINTS, FINGERS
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



def _sides(template: str) -> list[str]:
    return [template.format(s=s) for s in ("L", "R")]


def biped(prefix: str = "Bip01") -> list[str]:
    names = [f"{prefix}", f"{prefix} Pelvis", f"{prefix} Spine", f"{prefix} Spine1", f"{prefix} Spine2",
             f"{prefix} Neck", f"{prefix} Head", f"{prefix} HeadNub"]
    for s in ("L", "R"):
        names += [f"{prefix} {s} {b}" for b in ("Clavicle", "UpperArm", "UpperArmTwist", "UpperArmTwist1", "Forearm",
                                               "ForeTwist", "ForeTwist1", "Hand", "Thigh", "Calf", "Foot", "Toe0")]
        for finger in range(5):
            names += [f"{prefix} {s} Finger{finger}{link}" for link in ("", "1", "2", "Nub")]
    return names


def character_creator() -> list[str]:
    names = ["CC_Base_BoneRoot", "CC_Base_Hip", "CC_Base_Pelvis", "CC_Base_Waist", "CC_Base_Spine01",
             "CC_Base_Spine02", "CC_Base_NeckTwist01", "CC_Base_NeckTwist02", "CC_Base_Head", "CC_Base_JawRoot",
             "CC_Base_L_Eye", "CC_Base_R_Eye"]
    for s in ("L", "R"):
        names += [f"CC_Base_{s}_{b}" for b in ("Clavicle", "Upperarm", "UpperarmTwist01", "UpperarmTwist02",
                                               "Forearm", "ForearmTwist01", "ForearmTwist02", "ElbowShareBone",
                                               "Hand", "Thigh", "Calf", "Foot")]
        for finger in ("Thumb", "Index", "Mid", "Ring", "Pinky"):
            names += [f"CC_Base_{s}_{finger}{i}" for i in (1, 2, 3)]
    return names


def unreal(version: int) -> list[str]:
    spines = 5 if version == 5 else 3
    names = ["root", "pelvis", *(f"spine_{i:02d}" for i in range(1, spines + 1)), "neck_01", "head",
             "ik_hand_root", "ik_hand_gun"]
    if version == 5:
        names.append("neck_02")
    for s in ("l", "r"):
        names += [f"{b}_{s}" for b in ("clavicle", "upperarm", "upperarm_twist_01", "lowerarm", "lowerarm_twist_01",
                                       "hand", "thigh", "calf", "foot", "ball")]
        names.append(f"ik_hand_{s}")
        for finger in ("thumb", "index", "middle", "ring", "pinky"):
            names += [f"{finger}_{i:02d}_{s}" for i in (1, 2, 3)]
            if version == 5 and finger != "thumb":
                names.append(f"{finger}_metacarpal_{s}")
        if version == 5:
            names += [f"upperarm_twist_02_{s}", f"lowerarm_twist_02_{s}", f"upperarm_correctiveRoot_{s}"]
    return names


def vroid() -> list[str]:
    names = ["Root", "J_Bip_C_Hips", "J_Bip_C_Spine", "J_Bip_C_Chest", "J_Bip_C_UpperChest", "J_Bip_C_Neck",
             "J_Bip_C_Head", "J_Adj_L_FaceEye", "J_Adj_R_FaceEye", "J_Sec_Hair1_01", "J_Sec_L_Bust1"]
    for s in ("L", "R"):
        names += [f"J_Bip_{s}_{b}" for b in ("Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg",
                                             "Foot", "ToeBase")]
        names += [f"J_Sec_{s}_TopsUpperArm_01"]
        for finger in ("Thumb", "Index", "Middle", "Ring", "Little"):
            names += [f"J_Bip_{s}_{finger}{i}" for i in (1, 2, 3)]
    return names


def vrm_humanoid(version: int) -> list[str]:
    names = ["hips", "spine", "chest", "upperChest", "neck", "head", "jaw", "leftEye", "rightEye"]
    thumb = ("Metacarpal", "Proximal", "Distal") if version == 1 else ("Proximal", "Intermediate", "Distal")
    for s in ("left", "right"):
        names += [f"{s}{b}" for b in ("Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot")]
        names += [f"{s}Thumb{j}" for j in thumb]
        for finger in ("Index", "Middle", "Ring", "Little"):
            names += [f"{s}{finger}{j}" for j in ("Proximal", "Intermediate", "Distal")]
    return names


def _finger_bones(detection) -> dict[str, str]:
    return {role: bone for role, bone in detection.mapped.items() if role.split(".")[0] in FINGERS}


FAMILIES = {
    "biped": (biped(), {"upper_arm.L": "Bip01 L UpperArm", "forearm.R": "Bip01 R Forearm", "chest": "Bip01 Spine2",
                        "thumb.01.L": "Bip01 L Finger0", "thumb.03.L": "Bip01 L Finger02",
                        "index.01.R": "Bip01 R Finger1", "pinky.03.L": "Bip01 L Finger42"}),
    "biped_001": (biped("Bip001"), {"hand.L": "Bip001 L Hand", "middle.02.R": "Bip001 R Finger21"}),
    "character_creator": (character_creator(), {"upper_arm.L": "CC_Base_L_Upperarm", "spine": "CC_Base_Waist",
                                                "chest": "CC_Base_Spine02", "neck": "CC_Base_NeckTwist01",
                                                "jaw": "CC_Base_JawRoot", "middle.01.L": "CC_Base_L_Mid1"}),
    "unreal4": (unreal(4), {"chest": "spine_03", "forearm.L": "lowerarm_l", "thumb.01.R": "thumb_01_r"}),
    "unreal5": (unreal(5), {"chest": "spine_05", "neck": "neck_01", "index.01.L": "index_01_l"}),
    "vroid": (vroid(), {"chest": "J_Bip_C_UpperChest", "hips": "J_Bip_C_Hips", "forearm.L": "J_Bip_L_LowerArm",
                        "pinky.01.R": "J_Bip_R_Little1"}),
    "vrm0": (vrm_humanoid(0), {"chest": "upperChest", "thumb.01.L": "leftThumbProximal",
                               "thumb.02.L": "leftThumbIntermediate", "index.03.R": "rightIndexDistal"}),
    "vrm1": (vrm_humanoid(1), {"thumb.01.L": "leftThumbMetacarpal", "thumb.02.L": "leftThumbProximal",
                               "thumb.03.L": "leftThumbDistal", "pinky.02.R": "rightLittleIntermediate"}),
}


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_families_map_every_finger_joint_and_no_twist_bone(family):
    names, expected = FAMILIES[family]
    detection = detect_map(names)
    assert detection.ok, detection.missing_required
    fingers = _finger_bones(detection)
    assert len(fingers) == 30, sorted({f"{f}.{j}.{s}" for f in FINGERS for j in FINGER_JOINTS
                                       for s in "LR"} - set(fingers))
    for role, bone in expected.items():
        assert detection.mapped.get(role) == bone, (role, detection.mapped.get(role))
    for role, bone in detection.mapped.items():
        if role != "neck":  # Character Creator's neck is "NeckTwist01"
            assert not split_name(bone).helper, (role, bone)


def test_no_shipped_map_claims_these_families():
    """None of them has a built-in map, so the heuristic maps them (what the panel and the batch report)."""
    for names, _ in FAMILIES.values():
        assert detect_map(names).name == HEURISTIC


@pytest.mark.parametrize(("name", "finger", "helper"), [
    ("Bip01 L Finger0", ("thumb", 0), False), ("Bip01 R Finger12", ("index", 2), False),
    ("Bip01 L Finger4Nub", ("pinky", 0), True), ("leftThumbMetacarpal", ("thumb", 0), False),
    ("index_metacarpal_l", None, True), ("rightRingIntermediate", ("ring", 2), False),
    ("Bip01 L UpperArmTwist", None, True), ("CC_Base_L_ElbowShareBone", None, True),
])
def test_split_name_reads_finger_joints_and_helpers(name, finger, helper):
    part = split_name(name)
    assert (part.finger, part.helper) == (finger, helper)


def test_the_detection_summary_says_what_was_mapped_and_how():
    """What the batch summary records as ``rig_map``: every role with its bone, which came from name patterns,
    what is missing; JSON-ready."""
    import json

    detection = detect_map(biped())
    summary = json.loads(json.dumps(detection.summary()))
    assert summary["name"] == detection.name
    assert summary["mapped"] == dict(detection.mapped)
    assert summary["mapped"]["index.01.R"] == "Bip01 R Finger1"
    assert summary["by_pattern"] == sorted(detection.by_pattern)
    assert summary["missing"] == list(detection.missing)
    assert summary["missing_required"] == []
