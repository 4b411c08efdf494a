"""rigs/rigmap.py without Blender: rig-map files and their validation, the built-in maps, detection."""

import json
import subprocess
import sys

import pytest

from rigs import roles
from rigs.default_character.skeleton import skeleton
from rigs.rigmap import (
    HEURISTIC,
    MAPS_DIR,
    RigMapError,
    builtin_maps,
    check_order,
    detect_map,
    dumps,
    load_map,
    match_map,
    parse_map,
)
from tests.conftest import FIXTURES, REPO

FIXTURE_BONES = json.loads((FIXTURES / "rigs" / "rigs_bones.json").read_text())
MAP_FILES = sorted(MAPS_DIR.glob("*.json"))
# rigs_bones.json entry -> the map that must win for its bone list
FIXTURE_MAPS = {
    "genea_geneva_final": "genea_geneva",
    "genea_geneva_texture_fix": "genea_geneva",
    "robot_expressive": "robot_expressive",
    "cesium_man": "cesium_man",
    "rigged_figure": "rigged_figure",
}


def fixture_names(key):
    return [bone["name"] for bone in FIXTURE_BONES[key]["bones"]]


def write_map(tmp_path, data, name="mine.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def minimal(**extra):
    bones = {role: f"bone_{i}" for i, role in enumerate(sorted(roles.REQUIRED_ROLES))}
    return {"format": "sdt-rigmap", "version": 1, "name": "mine", "bones": bones, **extra}


# ---- built-in maps -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("path", MAP_FILES, ids=lambda p: p.stem)
def test_builtin_map_validates(path):
    """Each shipped map file loads, is named after its file, and maps every required role."""
    rigmap = load_map(path)
    assert rigmap.name == path.stem
    assert rigmap.description
    assert not roles.missing_required(rigmap.bones)


def test_builtin_maps_cover_the_expected_rigs():
    """builtin_maps() holds the eight shipped maps, and dumps() reproduces each file byte for byte."""
    maps = builtin_maps()
    assert sorted(maps) == ["cesium_man", "default", "genea_geneva", "mixamo", "rigged_figure", "rigify",
                            "rigify_metarig", "robot_expressive"]
    for name, rigmap in maps.items():
        assert dumps(rigmap) == (MAPS_DIR / f"{name}.json").read_text(encoding="utf-8")


@pytest.mark.parametrize("key", sorted(FIXTURE_MAPS))
def test_fixture_maps_name_real_bones(key):
    """Every bone a fixture rig's map names exists in that rig's bone list (GENEA's texture-fix file adds 'BVH:')."""
    names = set(fixture_names(key))
    prefix = "BVH:" if key.endswith("texture_fix") else ""
    missing = [b for b in builtin_maps()[FIXTURE_MAPS[key]].bones.values() if prefix + b not in names]
    assert missing == []


def test_default_map_is_the_identity():
    """The default character's bones are named after their roles."""
    assert all(role == bone for role, bone in builtin_maps()["default"].bones.items())


def test_rigify_controls_cover_every_mapped_role():
    """The generated-Rigify map names a control for each deform bone it maps."""
    rigify = builtin_maps()["rigify"]
    assert set(rigify.controls) == set(rigify.bones)
    assert rigify.control("upper_arm.L") == "upper_arm_fk.L"
    assert builtin_maps()["mixamo"].control("hand.L") == "mixamorig:LeftHand"


# ---- detection ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("key", sorted(FIXTURE_MAPS))
def test_detect_fixture_rig(key):
    """Detection on a fixture rig's bone list picks its own map, resolves every map bone and meets the requirements."""
    detection = detect_map(fixture_names(key))
    expected = builtin_maps()[FIXTURE_MAPS[key]]
    assert detection.name == expected.name
    assert detection.ok and detection.fit == 1.0
    assert set(detection.mapped) == set(expected.bones)
    assert set(detection.missing) == roles.ROLE_SET - set(expected.bones)
    assert set(detection.mapped.values()) <= set(fixture_names(key))


def test_detect_reports_actual_prefixed_names():
    """For the BVH:-prefixed GENEA file the mapped bones are the rig's own prefixed names."""
    detection = detect_map(fixture_names("genea_geneva_texture_fix"))
    assert detection.mapped["upper_arm.L"] == "BVH:b_l_arm"
    assert detection.score < len(detection.mapped)  # tolerant matches count 0.9


def test_robot_expressive_reports_its_gaps():
    """RobotExpressive maps four two-segment digits and no face, so the third joints, pinky and jaw are missing."""
    detection = detect_map(fixture_names("robot_expressive"))
    assert {"jaw", "pinky.01.L", "index.03.R", "eye.L"} <= set(detection.missing)
    assert detection.mapped["hand.L"] == "Palm2.L"
    assert detection.missing_required == ()


@pytest.mark.parametrize(("name", "extra"), [
    ("default", ["thigh.L", "shin.L", "foot.L"]),
    ("rigify_metarig", ["face", "lid.T.L", "brow.B.L", "palm.01.L", "heel.02.L"]),
    ("mixamo", ["mixamorig:Spine1", "mixamorig:HeadTop_End", "mixamorig:LeftHandIndex4", "mixamorig:LeftUpLeg"]),
])
def test_detect_builtin_name_lists(name, extra):
    """A rig holding exactly a built-in map's bones (plus unmapped extras) is detected as that map."""
    names = list(builtin_maps()[name].bones.values()) + extra
    detection = detect_map(names)
    assert (detection.name, detection.fit, detection.by_pattern) == (name, 1.0, frozenset())


def test_generated_rigify_beats_the_metarig():
    """A generated Rigify rig (DEF-, ORG-, MCH- bones and controls) is the rigify map, though the metarig map matches
    it tolerantly too."""
    rigify = builtin_maps()["rigify"]
    metarig = list(builtin_maps()["rigify_metarig"].bones.values())
    names = (list(rigify.bones.values()) + list(rigify.controls.values()) + [f"ORG-{n}" for n in metarig]
             + [f"MCH-{n}" for n in metarig[:10]] + ["root", "torso", "MCH-eyes_parent"])
    detection = detect_map(sorted(set(names)))
    assert detection.name == "rigify"
    assert dict(detection.mapped) == dict(rigify.bones)
    assert dict(detection.scores)["rigify_metarig"] < dict(detection.scores)["rigify"]


@pytest.mark.parametrize("prefix", ["mixamorig1:", "mixamorig_", "mixamorig", ""])
def test_detect_mixamo_name_variants(prefix):
    """Mixamo rigs with another namespace, an importer's '_' instead of ':', or none still detect as mixamo."""
    names = [b.replace("mixamorig:", prefix) for b in builtin_maps()["mixamo"].bones.values()]
    detection = detect_map(names)
    assert detection.name == "mixamo"
    assert len(detection.mapped) == len(names)
    assert detection.mapped["forearm.R"] == f"{prefix}RightForeArm"


def test_mixamo_without_fingers_is_still_mixamo():
    """A finger-less Mixamo rig detects as mixamo with every finger role listed as missing and no requirement unmet."""
    names = [b for b in builtin_maps()["mixamo"].bones.values() if "Hand" not in b or b.endswith("Hand")]
    detection = detect_map(names)
    assert detection.name == "mixamo" and detection.ok
    assert set(roles.FINGERS_L) | set(roles.FINGERS_R) <= set(detection.missing)


def test_a_map_naming_bones_the_rig_lacks_warns():
    """The mixamo map on a finger-less Mixamo rig says which of its bones are absent; a complete rig says nothing."""
    mixamo = builtin_maps()["mixamo"]
    names = [b for b in mixamo.bones.values() if "Hand" not in b or b.endswith("Hand")]
    detection = match_map(mixamo, names)
    assert detection.ok and len(detection.absent) == 30
    (warning,) = detection.warnings
    assert warning.startswith("rig map 'mixamo' names 30 bone(s) the armature does not have: thumb.01.L "
                              "('mixamorig:LeftHandThumb1')") and warning.endswith("those parts will not move")
    assert match_map(mixamo, list(mixamo.bones.values())).warnings == ()


def _parents(key):
    return {bone["name"]: bone["parent"] for bone in FIXTURE_BONES[key]["bones"]}


@pytest.mark.parametrize("key", sorted(FIXTURE_MAPS))
def test_fixture_rigs_keep_their_chains_in_order(key):
    """Every fixture rig's hierarchy agrees with its map: no chain role hangs below a later one."""
    check_order(detect_map(fixture_names(key)).mapped, _parents(key), key)
    default = {bone.name: bone.parent for bone in skeleton()}
    check_order(builtin_maps()["default"].bones, default, "default")


@pytest.mark.parametrize(("upper", "lower"), [("upper_arm.L", "forearm.L"), ("forearm.R", "hand.R"),
                                              ("spine", "chest"), ("index.01.L", "index.02.L")])
def test_swapped_roles_are_refused_with_the_bones_named(upper, lower):
    """A map with two chain roles swapped names both roles and bones instead of baking onto the wrong ones."""
    mapped = dict(detect_map(fixture_names("genea_geneva_final")).mapped)
    mapped[upper], mapped[lower] = mapped[lower], mapped[upper]
    with pytest.raises(RigMapError, match=rf"rig map swapped: {upper} \({mapped[upper]!r}\) hangs below {lower}"):
        check_order(mapped, _parents("genea_geneva_final"), "swapped")


UNREAL = ["root", "pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head", "clavicle_l", "upperarm_l",
          "upperarm_twist_01_l", "lowerarm_l", "lowerarm_twist_01_l", "hand_l", "clavicle_r", "upperarm_r",
          "lowerarm_r", "hand_r", "ik_hand_l", "ik_hand_r", "thigh_l", "calf_l", "foot_l"]
UNREAL += [f"{f}_0{j}_{s}" for s in "lr" for f in ("thumb", "index", "middle", "ring", "pinky") for j in (1, 2, 3)]


def test_unknown_rig_falls_back_to_name_patterns():
    """An Unreal-style skeleton with no built-in map is mapped from name patterns, helpers excluded."""
    detection = detect_map(UNREAL)
    assert detection.name == HEURISTIC and detection.rigmap is None and detection.ok
    assert detection.by_pattern == frozenset(detection.mapped)
    expected = {"hips": "pelvis", "spine": "spine_01", "chest": "spine_03", "neck": "neck_01", "head": "head",
                "shoulder.L": "clavicle_l", "upper_arm.L": "upperarm_l", "forearm.L": "lowerarm_l", "hand.L": "hand_l",
                "thumb.01.L": "thumb_01_l", "pinky.03.R": "pinky_03_r"}
    assert {role: detection.mapped[role] for role in expected} == expected


def test_map_gaps_are_filled_from_name_patterns():
    """Roles a built-in map misses are filled from name patterns and flagged as such."""
    names = [*builtin_maps()["cesium_man"].bones.values(), "Skeleton_jaw_joint", "LeftEye"]
    detection = detect_map(names)
    assert detection.name == "cesium_man"
    assert detection.by_pattern == {"jaw", "eye.L"}
    assert detection.mapped["jaw"] == "Skeleton_jaw_joint"


def test_nothing_matches():
    """A rig with no recognisable bone reports the empty heuristic with every role missing."""
    detection = detect_map(["Bone", "Bone.001", "Cube"])
    assert (detection.name, detection.score, len(detection.missing)) == (HEURISTIC, 0.0, len(roles.ROLES))
    assert not detection.ok
    assert "spine or chest" in detection.missing_required


def test_detection_saves_as_a_new_map(tmp_path):
    """A detection turns into a valid map that round-trips through a file."""
    detection = detect_map(UNREAL)
    path = tmp_path / "unreal.json"
    path.write_text(dumps(detection.to_rigmap("unreal", "UE mannequin")))
    loaded = load_map(path)
    assert dict(loaded.bones) == dict(detection.mapped) and loaded.name == "unreal"


def test_match_map_resolves_a_chosen_map():
    """match_map resolves one given map against a rig, tolerant of prefixes, without trying the others."""
    detection = match_map(builtin_maps()["genea_geneva"], fixture_names("genea_geneva_texture_fix"))
    assert detection.name == "genea_geneva" and detection.fit == 1.0


# ---- map validation errors ---------------------------------------------------------------------------------------

@pytest.mark.parametrize(("content", "problem"), [
    ("{not json", "is not valid JSON"),
    (json.dumps([1, 2]), "top level must be a JSON object"),
    (json.dumps(minimal(format="other")), "'format' must be 'sdt-rigmap'"),
    (json.dumps(minimal(version=2)), "unsupported 'version' 2"),
    (json.dumps(minimal(extra=1)), "unknown key(s): extra"),
    (json.dumps(minimal(name="")), "'name' must be a non-empty string"),
    (json.dumps(minimal(notes=[1])), "'notes' must be a string or a list of strings"),
])
def test_malformed_files_are_rejected(tmp_path, content, problem):
    """Bad JSON, a wrong format or version, unknown keys and bad fields each raise RigMapError naming the file."""
    path = write_map(tmp_path, content)
    with pytest.raises(RigMapError) as error:
        load_map(path)
    assert str(path) in str(error.value) and problem in str(error.value)


@pytest.mark.parametrize(("key", "table", "problem"), [
    ("axes", [1], "'axes' must be an object of group -> axis"),
    ("axes", {"fingers": "X"}, "unknown key(s) in 'axes': 'fingers'; allowed: jaw, eyelid, brow, thumb, finger"),
    ("axes", {"hand.L": "X"}, "unknown key(s) in 'axes': 'hand.L'"),
    ("axes", {"jaw": "x"}, "bad axis value(s) in 'axes': 'jaw': 'x'; an axis is one of X, -X, Y, -Y, Z, -Z"),
    ("axes", {"finger.L": "+Z"}, "'finger.L': '+Z'"),
    ("amounts", [70], "'amounts' must be an object of channel -> number"),
    ("amounts", {"eyelids": 70}, "unknown key(s) in 'amounts': 'eyelids'; allowed: eyelid, brow, jaw"),
    ("amounts", {"eyelid": "70"}, "bad value(s) in 'amounts': 'eyelid': '70' (a number from 0 to 180)"),
    ("amounts", {"brow": 0.5}, "'brow': 0.5 (a number from 0 to 0.2)"),
    ("amounts", {"jaw": True}, "'jaw': True (a number from 0 to 3)"),
])
def test_bad_axes_and_amounts_are_rejected(tmp_path, key, table, problem):
    """'axes' maps axis groups (optionally per side, or one role) to one of the six signed axes; 'amounts' sets
    how far a fully driven lid, brow or jaw moves, each a number within its range."""
    with pytest.raises(RigMapError) as error:
        load_map(write_map(tmp_path, minimal(**{key: table})))
    assert problem in str(error.value)


def test_axes_default_to_local_x_and_resolve_role_then_side_then_group(tmp_path):
    """Without 'axes' every role flexes about +X (brows slide along +Y); a role's key beats its side's and group's."""
    plain = load_map(write_map(tmp_path, minimal()))
    assert plain.axis("jaw") == (0, 1.0) and plain.axis("index.02.L") == (0, 1.0) and plain.axis("brow.R") == (1, 1.0)
    rigmap = parse_map(minimal(axes={"finger": "Z", "finger.R": "-Y", "thumb.02.R": "-Z", "jaw": "-X"}))
    assert rigmap.axis("middle.03.L") == (2, 1.0)
    assert rigmap.axis("middle.03.R") == (1, -1.0)
    assert rigmap.axis("thumb.02.R") == (2, -1.0) and rigmap.axis("thumb.01.R") == (0, 1.0)
    assert rigmap.axis("jaw") == (0, -1.0)
    assert parse_map(rigmap.to_json()).axes == rigmap.axes
    assert match_map(rigmap, ["x"]).axis("jaw") == (0, -1.0)
    with pytest.raises(KeyError, match="no rotation axis group"):
        rigmap.axis("hand.L")


def test_amounts_default_and_round_trip(tmp_path):
    """Without 'amounts' the defaults of roles.AMOUNTS apply; given ones survive to_json, detection and to_rigmap."""
    plain = load_map(write_map(tmp_path, minimal()))
    assert (plain.amount("eyelid"), plain.amount("brow"), plain.amount("jaw")) == (70.0, 0.026, 1.0)
    rigmap = parse_map(minimal(amounts={"eyelid": 35, "jaw": 0.5}))
    assert rigmap.amount("eyelid") == 35.0 and rigmap.amount("jaw") == 0.5 and rigmap.amount("brow") == 0.026
    assert parse_map(rigmap.to_json()).amounts == rigmap.amounts
    detection = match_map(rigmap, list(rigmap.bones.values()))
    assert detection.amount("eyelid") == 35.0
    assert detection.to_rigmap("copy").amounts == rigmap.amounts
    with pytest.raises(KeyError, match="no amount"):
        rigmap.amount("nose")


def test_shipped_axes_match_the_measured_rolls():
    """The axes measured in Blender (blender_tests/test_bridge_axes.py) are the ones the shipped maps carry."""
    maps = builtin_maps()
    assert maps["genea_geneva"].axis("index.02.L") == (2, -1.0)
    assert maps["genea_geneva"].explicit_axis("jaw") is None  # measured from the chin: its -X shut the mouth
    assert maps["rigify"].axis("thumb.01.L") == (2, 1.0) == maps["rigify_metarig"].axis("thumb.03.L")
    assert maps["default"].axes == {} and maps["mixamo"].axes == {}


def test_unknown_role_suggests_the_right_one(tmp_path):
    """An unknown role is named, with the closest real role suggested."""
    data = minimal()
    data["bones"]["upper_arm.l"] = "x"
    with pytest.raises(RigMapError, match=r"unknown role\(s\) in 'bones': 'upper_arm.l' \(did you mean 'upper_arm.L'"):
        load_map(write_map(tmp_path, data))


def test_one_bone_for_two_roles_is_rejected(tmp_path):
    """Mapping one bone to two roles names the bone and both roles."""
    data = minimal()
    data["bones"]["forearm.L"] = data["bones"]["upper_arm.L"]
    with pytest.raises(RigMapError, match=r"same bone is mapped to two roles.*for upper_arm.L and forearm.L"):
        load_map(write_map(tmp_path, data))


def test_missing_required_roles_are_listed(tmp_path):
    """A map without a torso bone or a right hand lists exactly those requirements."""
    data = minimal()
    for role in ("spine", "chest", "hand.R"):
        data["bones"].pop(role, None)
    with pytest.raises(RigMapError, match=r"mine.json: required role\(s\) not mapped: spine or chest, hand.R$"):
        load_map(write_map(tmp_path, data))


def test_role_given_twice_is_rejected(tmp_path):
    """A role key repeated in the JSON text is an error instead of silently keeping the last one."""
    text = json.dumps(minimal())[:-2] + ', "head": "other"}}'
    with pytest.raises(RigMapError, match="key 'head' appears twice"):
        load_map(write_map(tmp_path, text))


@pytest.mark.parametrize(("field", "value", "problem"), [
    ("bones", {"head": 3}, "bones['head'] must be a non-empty bone name"),
    ("bones", {"head": "x" * 64}, "longer than Blender's 63-byte limit"),
    ("controls", {"jaw": "jaw_ctrl"}, "'controls' names role(s) that 'bones' does not map: jaw"),
    ("controls", [], "'controls' must be an object"),
])
def test_bad_bone_entries_are_rejected(field, value, problem):
    """Non-string or over-long bone names and controls for unmapped roles are rejected with the offending entry."""
    data = minimal()
    data[field] = {**data["bones"], **value} if field == "bones" else value
    with pytest.raises(RigMapError) as error:
        parse_map(data, "test.json")
    assert str(error.value).startswith("rig map test.json: ") and problem in str(error.value)


def test_missing_file_is_reported(tmp_path):
    """A path that does not exist raises RigMapError naming it."""
    with pytest.raises(RigMapError, match=r"absent.json: cannot be read"):
        load_map(tmp_path / "absent.json")


def test_rigs_imports_without_bpy():
    """Importing the pure rigs modules in a fresh interpreter loads neither bpy, mathutils nor numpy."""
    code = ("import sys\nimport rigs.roles, rigs.names, rigs.rigmap, rigs.default_character\n"
            "import rigs.default_character.skeleton, rigs.default_character.mesh\n"
            "sys.exit(1 if {'bpy', 'mathutils', 'numpy', 'torch'} & set(sys.modules) else 0)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
