"""The UsdSkel writer on the default character: real usd-core, checked by UsdSkel's own evaluation and skinning."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdMedia, UsdSkel, UsdUtils

from rigs.default_character.mesh import body
from rigs.default_character.skeleton import skeleton
from sdt_core.cli.commands import main as cli_main
from sdt_core.errors import SdtError
from sdt_core.usdskel import SkelMesh, SkelScene, joint_paths, usd_identifier, writer
from sdt_core.usdskel.readback import compliance, read_joint_transforms
from sdt_core.usdskel.writer import audio_asset_path, write_usd
from tests.conftest import REPO

DEMO_WAV = REPO / "sdt_core" / "data" / "demo_speech.wav"
FRAMES = np.arange(1, 6)
FPS = 15.0


# ---- a scene: the default character, a few frames of real rotations, its skinned body and a box ---------------------
def bone_matrix(head, tail, z_axis) -> np.ndarray:
    """Blender's bone.matrix_local: local Y head -> tail, local Z the roll target made perpendicular."""
    y = np.subtract(tail, head) / np.linalg.norm(np.subtract(tail, head))
    z = np.asarray(z_axis, float) - np.dot(z_axis, y) * y
    z /= np.linalg.norm(z)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = np.cross(y, z), y, z, head
    return m


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    w = math.sqrt(max(0.0, 1 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + m[0, 0] - m[1, 1] - m[2, 2])) / 2, m[2, 1] - m[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - m[0, 0] + m[1, 1] - m[2, 2])) / 2, m[0, 2] - m[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - m[0, 0] - m[1, 1] + m[2, 2])) / 2, m[1, 0] - m[0, 1])
    return np.array([w, x, y, z])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def trs(t, q, s) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(np.asarray(q)) * np.asarray(s)[None, :]
    m[:3, 3] = t
    return m


def forward_kinematics(scene: SkelScene) -> np.ndarray:
    """(F, J, 4, 4) armature-space joint matrices: parent @ T R S of each joint, frame by frame."""
    out = np.zeros((scene.num_frames, scene.num_joints, 4, 4))
    for f in range(scene.num_frames):
        for j, parent in enumerate(scene.joint_parents):
            local = trs(scene.translations[f, j], scene.rotations[f, j], scene.scales[f, j])
            out[f, j] = local if parent < 0 else out[f, parent] @ local
    return out


def box(centre, size) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """An axis-aligned box: points, counts, indices and face-varying normals."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * size / 2 + centre
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    normals = [(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)]
    return corners, np.full(6, 4), np.ravel(faces), np.repeat(np.asarray(normals, float), 4, axis=0)


def make_scene(audio: str | None = None) -> SkelScene:
    bones = skeleton()
    names = [b.name for b in bones]
    index = {n: i for i, n in enumerate(names)}
    parents = np.array([index[b.parent] if b.parent else -1 for b in bones])
    bind = np.stack([bone_matrix(b.head, b.tail, b.z_axis) for b in bones])
    rest = np.stack([bind[j] if p < 0 else np.linalg.inv(bind[p]) @ bind[j] for j, p in enumerate(parents)])
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(len(bones), 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    frames, joints = len(FRAMES), len(bones)
    translations = np.zeros((frames, joints, 3))
    rotations = np.zeros((frames, joints, 4))
    scales = np.ones((frames, joints, 3))
    for f in range(frames):
        for j in range(joints):
            angle = 0.0 if f == 0 else 0.6 * math.sin(0.9 * f + j)  # frame 1 is the rest pose
            basis = np.r_[math.cos(angle / 2), math.sin(angle / 2) * axes[j]]
            rotations[f, j] = quat_mul(matrix_to_quat(rest[j][:3, :3]), basis)
            translations[f, j] = rest[j][:3, 3]
    translations[1:, index["hips"]] += [[0.01 * f, -0.02 * f, 0.005 * f] for f in range(1, frames)]
    scales[2:, index["head"]] = 1.25  # representable exactly in half precision, like every scale here
    scales[3, index["hand.L"]] = (1.0, 0.75, 1.5)
    # What the file stores: float32 translations and rotations, half scales. Round the input the same way, so that
    # the comparison measures the writer and UsdSkel, not the storage precision.
    translations = translations.astype(np.float32).astype(np.float64)
    rotations = rotations.astype(np.float32).astype(np.float64)

    data = body()
    k = max(len(w) for w in data.weights)
    joint_indices = np.zeros((len(data.verts), k), int)
    joint_weights = np.zeros((len(data.verts), k))
    for v, weights in enumerate(data.weights):
        for slot, (name, weight) in enumerate(weights.items()):
            joint_indices[v, slot], joint_weights[v, slot] = index[name], weight
    joint_weights /= joint_weights.sum(axis=1, keepdims=True)
    points = np.asarray(data.verts, np.float32).astype(np.float64)
    mesh = SkelMesh("Body.001", points, [len(face) for face in data.faces], np.concatenate(data.faces),
                    joint_indices, joint_weights)
    head = bind[index["head"]][:3, 3]
    box_points, counts, indices, normals = box(head + np.array([0.0, 0.0, 0.1]), np.array([0.05, 0.05, 0.05]))
    hat = SkelMesh("Hat", box_points, counts, indices, np.full((8, 1), index["head"]), np.ones((8, 1)),
                   normals=normals, display_color=(0.8, 0.1, 0.1))
    world = np.eye(4)
    world[:3, :3] = quat_to_matrix(np.array([math.cos(0.3), 0.0, 0.0, math.sin(0.3)]))  # turned 34 degrees about Z
    world[:3, 3] = (1.0, 2.0, 0.0)
    return SkelScene(name="SDT Character", fps=FPS, start_frame=1, end_frame=int(FRAMES[-1]), meters_per_unit=1.0,
                     root_transform=world, joint_names=names, joint_parents=parents, bind_transforms=bind,
                     rest_transforms=rest, frames=FRAMES, translations=translations, rotations=rotations,
                     scales=scales, animation_name="demo|take 3", meshes=[mesh, hat], audio_path=audio,
                     audio_start_frame=2)


@pytest.fixture(scope="module")
def audio_file(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("media") / "audio"
    folder.mkdir()
    return Path(shutil.copy(DEMO_WAV, folder / "speech.wav"))


@pytest.fixture(scope="module")
def scene(audio_file) -> SkelScene:
    return make_scene(str(audio_file))


@pytest.fixture(scope="module", params=[".usda", ".usdc"])
def written(request, scene, audio_file) -> Path:
    out = audio_file.parent.parent / "out" / f"character{request.param}"
    return write_usd(scene, out)


# ---- the file -------------------------------------------------------------------------------------------------------
def test_compliance_checker_passes(written):
    checks = compliance(written)
    assert checks["failed_checks"] == [] and checks["errors"] == [], checks


@pytest.mark.filterwarnings("ignore:Use of UsdUtils.ComplianceChecker is deprecated:DeprecationWarning")
def test_compliance_checker_signature_of_the_brief(written):
    """The same checker, constructed exactly as Blender's own USD export test does."""
    checker = UsdUtils.ComplianceChecker(arkit=False, skipARKitRootLayerCheck=False, rootPackageOnly=False,
                                         skipVariants=False, verbose=False)
    checker.CheckCompliance(str(written))
    assert list(checker.GetFailedChecks()) == [] and list(checker.GetErrors()) == []


def test_stage_metadata_and_layout(written, scene):
    stage = Usd.Stage.Open(str(written))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == FPS and stage.GetFramesPerSecond() == FPS
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1.0, 5.0)
    root = stage.GetDefaultPrim()
    assert root.GetPath() == Sdf.Path("/SDT_Character") and root.IsA(UsdSkel.Root)
    children = {c.GetName(): c.GetTypeName() for c in root.GetChildren()}
    assert children == {"Skeleton": "Skeleton", "Body_001": "Mesh", "Hat": "Mesh", "Audio": "SpatialAudio"}
    xform = UsdGeom.Xformable(root)
    assert [op.GetOpType() for op in xform.GetOrderedXformOps()] == [UsdGeom.XformOp.TypeTransform]
    usd_world = np.array(xform.ComputeLocalToWorldTransform(Usd.TimeCode.Default()))
    np.testing.assert_allclose(usd_world.T, scene.root_transform, atol=1e-12)  # USD is row-vector: transposed
    np.testing.assert_allclose(usd_world[3, :3], (1.0, 2.0, 0.0))


def test_joints_hierarchy_and_names(written, scene):
    stage = Usd.Stage.Open(str(written))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/SDT_Character/Skeleton"))
    joints = [str(t) for t in skel.GetJointsAttr().Get()]
    assert joints[:5] == ["hips", "hips/spine", "hips/spine/chest", "hips/spine/chest/neck",
                          "hips/spine/chest/neck/head"]
    assert "hips/spine/chest/shoulder_L/upper_arm_L/forearm_L/hand_L/index_01_L" in joints
    assert list(skel.GetJointNamesAttr().Get()) == scene.joint_names  # Blender's names, kept
    topology = UsdSkel.Topology(skel.GetJointsAttr().Get())
    assert topology.Validate()[0]
    assert list(topology.GetParentIndices()) == scene.joint_parents.tolist()


def test_bind_and_rest_transforms(written, scene):
    data = read_joint_transforms(written)
    np.testing.assert_allclose(data["bind_transforms"], scene.bind_transforms, atol=1e-12)
    np.testing.assert_allclose(data["rest_transforms"], scene.rest_transforms, atol=1e-12)


def test_animation_samples_and_binding(written, scene):
    stage = Usd.Stage.Open(str(written))
    skel_prim = stage.GetPrimAtPath("/SDT_Character/Skeleton")
    assert skel_prim.HasAPI(UsdSkel.BindingAPI)
    anim = UsdSkel.Animation(UsdSkel.BindingAPI(skel_prim).GetAnimationSource())
    assert anim.GetPath() == Sdf.Path("/SDT_Character/Skeleton/demo_take_3")
    assert list(anim.GetJointsAttr().Get()) == list(scene.joint_paths())
    for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr()):
        assert attr.GetTimeSamples() == [float(f) for f in FRAMES]
    assert anim.GetRotationsAttr().GetTypeName() == Sdf.ValueTypeNames.QuatfArray
    assert anim.GetScalesAttr().GetTypeName() == Sdf.ValueTypeNames.Half3Array
    q = anim.GetRotationsAttr().Get(3)[4]
    np.testing.assert_allclose([q.GetReal(), *q.GetImaginary()], scene.rotations[2, 4], atol=1e-7)


def test_skel_space_joints_match_forward_kinematics(written, scene):
    data = read_joint_transforms(written, FRAMES.tolist())
    expected = forward_kinematics(scene)
    assert data["joint_order"] == scene.joint_names
    assert data["animation"] == "/SDT_Character/Skeleton/demo_take_3"
    assert (data["fps"], data["start"], data["end"]) == (FPS, 1.0, 5.0)
    np.testing.assert_allclose(data["root_world"], scene.root_transform, atol=1e-12)
    assert not np.allclose(expected[4], expected[0], atol=1e-2)  # the pose really moves
    for f, frame in enumerate(FRAMES.tolist()):
        got = np.stack([data["skel_transforms"][frame][name] for name in scene.joint_names])
        np.testing.assert_allclose(got, expected[f], rtol=1e-6, atol=1e-5)
        local = np.stack([data["local_transforms"][frame][name] for name in scene.joint_names])
        np.testing.assert_allclose(local[1], trs(scene.translations[f, 1], scene.rotations[f, 1],
                                                 scene.scales[f, 1]), rtol=1e-6, atol=1e-5)
    rest_pose = np.stack([data["skel_transforms"][1][name] for name in scene.joint_names])
    np.testing.assert_allclose(rest_pose, scene.bind_transforms, atol=1e-5)  # frame 1 is the rest pose


def test_skinning_gives_the_linear_blend_of_the_joints(written, scene):
    stage = Usd.Stage.Open(str(written))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache.Populate(root, Usd.PrimDefaultPredicate)
    skel_query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/SDT_Character/Skeleton")))
    mesh_prim = stage.GetPrimAtPath("/SDT_Character/Body_001")
    binding = UsdSkel.BindingAPI(mesh_prim)
    assert mesh_prim.HasAPI(UsdSkel.BindingAPI)
    assert binding.GetSkeletonRel().GetTargets() == [Sdf.Path("/SDT_Character/Skeleton")]
    assert binding.GetJointIndicesPrimvar().GetInterpolation() == UsdGeom.Tokens.vertex
    assert binding.GetJointIndicesPrimvar().GetElementSize() == scene.meshes[0].joint_indices.shape[1]
    assert np.array(binding.GetGeomBindTransformAttr().Get()).tolist() == np.eye(4).tolist()
    assert UsdGeom.Mesh(mesh_prim).GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
    skinning = cache.GetSkinningQuery(mesh_prim)
    time = Usd.TimeCode(4)
    points = UsdGeom.Mesh(mesh_prim).GetPointsAttr().Get()
    assert skinning.ComputeSkinnedPoints(skel_query.ComputeSkinningTransforms(time), points, time)
    mesh = scene.meshes[0]
    joints = forward_kinematics(scene)[3] @ np.linalg.inv(scene.bind_transforms)  # (J, 4, 4) skinning matrices
    rest = np.c_[mesh.points, np.ones(len(mesh.points))]
    moved = np.einsum("vk,vkab,vb->va", mesh.joint_weights, joints[mesh.joint_indices], rest)[:, :3]
    assert np.abs(moved - mesh.points).max() > 0.05  # the body really deforms
    np.testing.assert_allclose(np.array(points), moved, rtol=1e-5, atol=1e-5)


def test_mesh_extent_normals_and_colour(written, scene):
    stage = Usd.Stage.Open(str(written))
    hat = UsdGeom.Mesh(stage.GetPrimAtPath("/SDT_Character/Hat"))
    np.testing.assert_allclose(np.array(hat.GetExtentAttr().Get()),
                               [scene.meshes[1].points.min(0), scene.meshes[1].points.max(0)], atol=1e-6)
    assert hat.GetNormalsInterpolation() == UsdGeom.Tokens.faceVarying
    assert len(hat.GetNormalsAttr().Get()) == 24
    np.testing.assert_allclose(np.array(hat.GetDisplayColorPrimvar().Get()), [[0.8, 0.1, 0.1]], atol=1e-6)
    body_mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/SDT_Character/Body_001"))
    assert not body_mesh.GetNormalsAttr().HasAuthoredValue()
    assert len(body_mesh.GetFaceVertexCountsAttr().Get()) == len(scene.meshes[0].face_vertex_counts)


def test_spatial_audio_with_a_relative_path(written, audio_file):
    stage = Usd.Stage.Open(str(written))
    audio = UsdMedia.SpatialAudio(stage.GetPrimAtPath("/SDT_Character/Audio"))
    assert audio.GetFilePathAttr().Get().path == "../audio/speech.wav"
    assert audio.GetAuralModeAttr().Get() == UsdMedia.Tokens.nonSpatial
    assert audio.GetPlaybackModeAttr().Get() == UsdMedia.Tokens.onceFromStartToEnd
    assert audio.GetStartTimeAttr().Get() == Sdf.TimeCode(2) and audio.GetEndTimeAttr().Get() == Sdf.TimeCode(5)
    info = read_joint_transforms(written)["audio"]
    assert Path(info["resolved"]).resolve() == audio_file.resolve()
    assert (info["start_time"], info["end_time"], info["aural_mode"]) == (2.0, 5.0, "nonSpatial")


def test_the_file_and_its_audio_move_together(written, tmp_path):
    moved = tmp_path / "elsewhere"
    shutil.copytree(written.parent.parent, moved)
    info = read_joint_transforms(moved / "out" / written.name)["audio"]
    assert Path(info["resolved"]).resolve() == (moved / "audio" / "speech.wav").resolve()


def test_audio_asset_path_forms(tmp_path):
    assert audio_asset_path(str(tmp_path / "a.wav"), tmp_path) == "./a.wav"
    assert audio_asset_path(str(tmp_path / "s" / "a.wav"), tmp_path) == "./s/a.wav"
    assert audio_asset_path(str(tmp_path / "a.wav"), tmp_path / "x") == "../a.wav"


def test_usd_extension_writes_crate_and_no_audio_prim_without_audio(tmp_path):
    out = write_usd(make_scene(None), tmp_path / "plain.usd")
    assert out.read_bytes()[:8] == b"PXR-USDC"
    stage = Usd.Stage.Open(str(out))
    assert not stage.GetPrimAtPath("/SDT_Character/Audio")
    assert read_joint_transforms(out)["audio"] is None
    with pytest.raises(SdtError, match="must end in one of"):
        write_usd(make_scene(None), tmp_path / "plain.abc")


# ---- names ----------------------------------------------------------------------------------------------------------
def test_identifiers_and_unique_sibling_paths():
    assert usd_identifier("upper_arm.L") == "upper_arm_L"
    assert usd_identifier("3D bone") == "_3D_bone"
    assert usd_identifier("Kopf-ä") == "Kopf__"
    assert usd_identifier("") == "_"
    assert joint_paths(["root", "a.L", "a_L", "b"], np.array([-1, 0, 0, 1])) == \
        ["root", "root/a_L", "root/a_L_1", "root/a_L/b"]
    assert joint_paths(["x", "x"], np.array([-1, -1])) == ["x", "x_1"]


def test_colliding_mesh_names_are_made_unique(tmp_path):
    scene = make_scene(None)
    scene.meshes[1].name = "Skeleton"
    stage = Usd.Stage.Open(str(write_usd(scene, tmp_path / "names.usda")))
    assert stage.GetPrimAtPath("/SDT_Character/Skeleton_1").GetTypeName() == "Mesh"


# ---- the scene file and its validation ------------------------------------------------------------------------------
def test_scene_save_load_roundtrip(scene, tmp_path):
    path = scene.save(tmp_path / "scene.npz")
    back = SkelScene.load(path)
    for key in ("name", "fps", "start_frame", "end_frame", "meters_per_unit", "joint_names", "animation_name",
                "audio_path", "audio_start_frame"):
        assert getattr(back, key) == getattr(scene, key), key
    for key in ("root_transform", "joint_parents", "bind_transforms", "rest_transforms", "frames", "translations",
                "rotations", "scales"):
        np.testing.assert_array_equal(getattr(back, key), getattr(scene, key), err_msg=key)
    assert [m.name for m in back.meshes] == ["Body.001", "Hat"]
    assert back.meshes[0].normals is None and back.meshes[0].display_color is None
    for got, want in zip(back.meshes, scene.meshes, strict=True):
        for key in ("points", "face_vertex_counts", "face_vertex_indices", "joint_indices", "joint_weights"):
            np.testing.assert_array_equal(getattr(got, key), getattr(want, key), err_msg=key)
    np.testing.assert_array_equal(back.meshes[1].normals, scene.meshes[1].normals)
    back.validate()


def test_scene_load_refuses_other_files(tmp_path):
    other = tmp_path / "other.npz"
    np.savez(other, header=np.asarray(json.dumps({"format": "sdt-take", "version": 1})))
    with pytest.raises(SdtError, match="is not a skeleton scene file"):
        SkelScene.load(other)
    np.savez(other, header=np.asarray(json.dumps({"format": "sdt-skel-scene", "version": 2})))
    with pytest.raises(SdtError, match="version 2 is not 1"):
        SkelScene.load(other)
    np.savez(other, something=np.zeros(3))
    with pytest.raises(SdtError, match="cannot read skeleton scene file"):
        SkelScene.load(other)
    with pytest.raises(SdtError, match="cannot read"):
        SkelScene.load(tmp_path / "missing.npz")


def _break(scene: SkelScene, what: str) -> None:
    mesh = scene.meshes[0]
    if what == "fps":
        scene.fps = 0.0
    elif what == "parent":
        scene.joint_parents[1] = 5
    elif what == "shape":
        scene.rotations = scene.rotations[..., :3]
    elif what == "nan":
        scene.translations[2, 3, 1] = np.nan
    elif what == "quat":
        scene.rotations[1, 2] *= 1.1
    elif what == "weights":
        mesh.joint_weights[10, 0] += 0.2
    elif what == "index":
        mesh.joint_indices[5, 0] = scene.num_joints
    elif what == "faces":
        mesh.face_vertex_counts[0] += 1
    elif what == "matrix":
        scene.bind_transforms[0, 3, 0] = 0.5
    elif what == "frames":
        scene.frames = scene.frames[::-1].copy()
    elif what == "range":
        scene.end_frame = 3
    elif what == "audio":
        scene.audio_path = "/no/such/speech.wav"


@pytest.mark.parametrize(("what", "message"), [
    ("fps", "fps must be a positive number"),
    ("parent", r"joint 1 \('spine'\) has parent 5: every parent must come before its child"),
    ("shape", r"rotations must have shape \(5, 56, 4\)"),
    ("nan", "translations hold NaN"),
    ("quat", "is not a unit quaternion"),
    ("weights", "joint_weights of point 10 sum to 1.2, not 1"),
    ("index", "joint_indices hold index 56, out of range for 56 joints"),
    ("faces", "face_vertex_counts add up to"),
    ("matrix", "bind_transforms are not affine matrices"),
    ("frames", "frames must increase strictly"),
    ("range", "lie outside the scene range 1..3"),
    ("audio", "audio file /no/such/speech.wav does not exist"),
])
def test_validate_names_the_problem(what, message, tmp_path):
    scene = make_scene(None)
    _break(scene, what)
    with pytest.raises(SdtError, match=message):
        scene.validate()


# ---- atomic writing -------------------------------------------------------------------------------------------------
def test_a_failed_write_keeps_the_existing_file(tmp_path, monkeypatch):
    out = write_usd(make_scene(None), tmp_path / "keep.usda")
    before = out.read_bytes()
    bad = make_scene(None)
    bad.rotations[0, 0] = 0.0
    with pytest.raises(SdtError, match="unit quaternion"):
        write_usd(bad, out)

    def crash() -> int:  # fails after the temp file was fully exported, before the rename
        raise OSError("disk gone")

    monkeypatch.setattr(writer, "_umask", crash)
    with pytest.raises(OSError, match="disk gone"):
        write_usd(make_scene(None), out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.usda"]


def test_rewriting_a_file_opened_in_this_process_shows_the_new_content(tmp_path):
    out = write_usd(make_scene(None), tmp_path / "again.usda")
    stage = Usd.Stage.Open(str(out))
    scene = make_scene(None)
    scene.fps = 24.0
    write_usd(scene, out)
    assert stage.GetTimeCodesPerSecond() == 24.0
    assert read_joint_transforms(out)["fps"] == 24.0


# ---- the worker and the CLI -----------------------------------------------------------------------------------------
def test_worker_writes_usd_end_to_end(scene, tmp_path):
    scene_file = scene.save(tmp_path / "scene.npz")
    request = tmp_path / "req.json"
    request.write_text(json.dumps({"task": "write_usd", "scene": str(scene_file),
                                   "output": str(tmp_path / "w" / "worker.usdc")}))
    result = subprocess.run([sys.executable, "-m", "sdt_core", "worker", str(request)], capture_output=True,
                            text=True, cwd=REPO, timeout=120)
    assert result.returncode == 0, result.stderr
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert lines[-1] == {"result": str(tmp_path / "w" / "worker.usdc")}
    assert any(line.get("stage") == "writing USD" for line in lines[:-1])
    assert compliance(lines[-1]["result"])["failed_checks"] == []
    assert read_joint_transforms(lines[-1]["result"])["joint_order"] == scene.joint_names

    request.write_text(json.dumps({"task": "write_usd", "scene": str(tmp_path / "nope.npz"), "output": "x.usd"}))
    result = subprocess.run([sys.executable, "-m", "sdt_core", "worker", str(request)], capture_output=True,
                            text=True, cwd=REPO, timeout=120)
    assert result.returncode == 2
    assert "cannot read skeleton scene file" in json.loads(result.stdout.splitlines()[-1])["error"]


def test_usd_inspect_json_and_check(written, scene, capsys):
    assert cli_main(["usd-inspect", str(written), "--frames", "1,4", "--json", "--check"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["compliance"]["failed_checks"] == [] and report["compliance"]["errors"] == []
    assert (report["fps"], report["start"], report["end"]) == (FPS, 1.0, 5.0)
    assert len(report["joint_order"]) == scene.num_joints == 56
    assert sorted(report["skel_transforms"]) == ["1", "4"]
    np.testing.assert_allclose(report["skel_transforms"]["4"]["hand.L"],
                               forward_kinematics(scene)[3][scene.joint_names.index("hand.L")], atol=1e-5)
    assert cli_main(["usd-inspect", str(written)]) == 0
    text = capsys.readouterr().out
    assert "56 joints" in text and "compliance: passed" in text


def test_usd_inspect_check_fails_on_a_non_compliant_file(tmp_path, capsys):
    """A skinned mesh without SkelBindingAPI applied: the checker's SkelBindingAPIAppliedChecker fails it."""
    out = write_usd(make_scene(None), tmp_path / "bad.usda")
    stage = Usd.Stage.Open(str(out))
    stage.GetPrimAtPath("/SDT_Character/Hat").RemoveAPI(UsdSkel.BindingAPI)
    stage.GetRootLayer().Save()
    assert cli_main(["usd-inspect", str(out), "--check"]) == 1
    captured = capsys.readouterr()
    assert "compliance: failed" in captured.out and "SkelBindingAPI" in captured.err
