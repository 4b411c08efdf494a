"""Lifting a 2-D take onto a rig: rig measurements, scaling, arms, the lifted take, resampling and bad input.

Data are real: the procedural benchmark speaker on CMU ARCTIC speech, the OpenPose fixture (a real signer), the demo
take of the reference model, and the rest poses of two real glTF rigs (CesiumMan in A-pose, RobotExpressive in
T-pose with very different proportions). The helpers here are shared with the other ``test_lifting_*`` modules.
"""

from __future__ import annotations

import functools
import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sdt_core.errors import KeypointError
from sdt_core.keypoints import FROM_137, L_ELBOW, L_SHOULDER, L_WRIST, R_ELBOW, R_SHOULDER, R_WRIST, from_openpose137
from sdt_core.lifting import LiftedTake, RigMeasurements, fit_plane_map, lift_take, resample
from sdt_core.lifting.arms import FLIP_DEPTH
from tests.conftest import FIXTURES, REFERENCE, REPO, SPEECH
from tests.core.dataset.test_layout import read_openpose_fixture

RIGS = FIXTURES / "rigs"

# ---------------------------------------------------------------------------------------------------------------
# Real data, built once per session


@functools.cache
def synthetic_keypoints() -> np.ndarray:
    """The benchmark speaker on ARCTIC a0007: ``(60, 121, 2)`` at 15 fps.

    Its head turns in the image plane only (``HeadMotion(yaw=0, pitch=0)``, as the version-1 speaker's did), so
    that the face tests can take the eye line's tilt as the true roll and any pitch as an error.
    """
    from sdt_core.audio.decode import load_audio
    from sdt_core.synthetic.speaker import HeadMotion, synthesize_speaker

    take = synthesize_speaker(load_audio(SPEECH / "arctic" / "arctic_a0007.wav"), 0,
                              head=HeadMotion(yaw=0.0, pitch=0.0))
    return from_openpose137(np.swapaxes(take.pose, 1, 2)).astype(np.float64)


@functools.cache
def openpose_take() -> tuple[np.ndarray, np.ndarray, float]:
    """The OpenPose fixture: ``(keypoints (93, 121, 2), confidence (93, 121), fps 24)``."""
    pose, fps = read_openpose_fixture()
    xyc = np.swapaxes(pose, 1, 2).astype(np.float64)  # (N, 137, 3)
    return from_openpose137(xyc), xyc[:, list(FROM_137), 2], float(fps)


@functools.cache
def demo_keypoints() -> np.ndarray:
    """The take ``sdt demo`` makes: bundled speech, reference checkpoint with Oliver's statistics, seed 0.

    ``(180, 121, 2)`` at 15 fps; the weights are random, so this is noisy motion at the right scale.
    """
    from sdt_core.data import DEMO_SPEECH, SPEAKER_STATS
    from sdt_core.formats.reference_import import load_reference
    from sdt_core.inference.generate_file import generate_take
    from sdt_core.keypoints import load_reference_speaker_stats

    stats = load_reference_speaker_stats(SPEAKER_STATS, "oliver")
    model = load_reference(REFERENCE / "sdt_bp_random.pth", speaker=stats, name="reference-random")
    return generate_take(model, DEMO_SPEECH, seed=0).keypoints.astype(np.float64)


def _read_glb(path: Path) -> tuple[dict, bytes]:
    data = path.read_bytes()
    _magic, _version, length = struct.unpack_from("<4sII", data, 0)
    offset, chunks = 12, []
    while offset < length:
        size, _kind = struct.unpack_from("<II", data, offset)
        chunks.append(data[offset + 8 : offset + 8 + size])
        offset += 8 + size
    return json.loads(chunks[0]), chunks[1]


def _quat_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _node_positions(doc: dict) -> dict[str, np.ndarray]:
    """World positions of every glTF node from the node TRS hierarchy, converted to Blender axes (x, −z, y)."""
    nodes = doc["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    cache: dict[int, np.ndarray] = {}

    def world(i: int) -> np.ndarray:
        if i not in cache:
            n = nodes[i]
            m = np.eye(4)
            if "matrix" in n:
                m = np.array(n["matrix"], np.float64).reshape(4, 4).T  # glTF matrices are column-major
            else:
                m[:3, :3] = _quat_matrix(n.get("rotation", [0, 0, 0, 1])) * np.asarray(n.get("scale", [1, 1, 1]))
                m[:3, 3] = n.get("translation", [0, 0, 0])
            cache[i] = world(parent[i]) @ m if i in parent else m
        return cache[i]

    return {n.get("name", str(i)): np.array([world(i)[0, 3], -world(i)[2, 3], world(i)[1, 3]])
            for i, n in enumerate(nodes)}


def _bind_positions(doc: dict, binary: bytes) -> dict[str, np.ndarray]:
    """Joint positions of the first skin's bind pose (inverse bind matrices inverted), in the skin's own axes."""
    skin = doc["skins"][0]
    acc = doc["accessors"][skin["inverseBindMatrices"]]
    view = doc["bufferViews"][acc["bufferView"]]
    ibm = np.frombuffer(binary, "<f4", acc["count"] * 16, view.get("byteOffset", 0) + acc.get("byteOffset", 0))
    ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1).astype(np.float64)
    return {doc["nodes"][j]["name"]: np.linalg.inv(ibm[k])[:3, 3] for k, j in enumerate(skin["joints"])}


@functools.cache
def a_pose_rig() -> RigMeasurements:
    """CesiumMan's rest pose (arms ~27° below horizontal, metres, long arms for its narrow shoulders)."""
    p = _node_positions(_read_glb(RIGS / "cesium_man" / "CesiumMan.glb")[0])
    return RigMeasurements.from_joints(
        shoulder_right=p["Skeleton_arm_joint_R"], elbow_right=p["Skeleton_arm_joint_R__2_"],
        wrist_right=p["Skeleton_arm_joint_R__3_"], shoulder_left=p["Skeleton_arm_joint_L__4_"],
        elbow_left=p["Skeleton_arm_joint_L__3_"], wrist_left=p["Skeleton_arm_joint_L__2_"],
        neck=p["Skeleton_neck_joint_1"], head=p["Skeleton_neck_joint_2"], name="CesiumMan")


@functools.cache
def t_pose_rig() -> RigMeasurements:
    """RobotExpressive's bind pose (T-pose, tiny skin units, short upper arms and long forearms)."""
    p = _bind_positions(*_read_glb(RIGS / "robot_expressive" / "RobotExpressive.glb"))
    return RigMeasurements.from_joints(
        shoulder_right=p["UpperArm.R"], elbow_right=p["LowerArm.R"], wrist_right=p["Palm2.R"],
        shoulder_left=p["UpperArm.L"], elbow_left=p["LowerArm.L"], wrist_left=p["Palm2.L"], neck=p["Neck"],
        head=p["Head"], hand_tip_right=p["Middle1.R"], hand_tip_left=p["Middle1.L"], name="RobotExpressive")


RIG_MAKERS = {"a_pose": a_pose_rig, "t_pose": t_pose_rig}


def take_keypoints(name: str) -> tuple[np.ndarray, float, np.ndarray | None]:
    """``(keypoints, fps, confidence or None)`` of one of the real takes."""
    if name == "synthetic":
        return synthetic_keypoints(), 15.0, None
    if name == "openpose":
        kp, conf, fps = openpose_take()
        return kp, fps, conf
    return demo_keypoints(), 15.0, None


_LIFTED: dict[tuple, LiftedTake] = {}


def lifted(name: str, rig: str, **kwargs) -> LiftedTake:
    """``lift_take`` of a real take on a real rig, cached (treat the result as read-only)."""
    key = (name, rig, tuple(sorted(kwargs.items())))
    if key not in _LIFTED:
        kp, fps, conf = take_keypoints(name)
        _LIFTED[key] = lift_take(kp, fps, RIG_MAKERS[rig](), valid=conf, **kwargs)
    return _LIFTED[key]


TAKES = ("synthetic", "openpose", "demo")



# ---------------------------------------------------------------------------------------------------------------
# Rig measurements


def test_rig_measurements_cross_json_unchanged():
    """Rig measurements survive to_dict, JSON text and from_dict exactly, for both real rigs."""
    for make in RIG_MAKERS.values():
        rig = make()
        assert RigMeasurements.from_dict(json.loads(json.dumps(rig.to_dict()))) == rig


def test_real_rigs_have_different_proportions():
    """The A-pose and T-pose rigs differ in units, arm elevation and arm-to-shoulder proportions."""
    a, t = a_pose_rig(), t_pose_rig()
    assert a.shoulder_width > 10 * t.shoulder_width  # metres against tiny skin units
    assert a.upper_arm_right / a.shoulder_width > 1.2 and t.upper_arm_right / t.shoulder_width < 0.5
    assert t.forearm_right > 2 * t.upper_arm_right and t.hand_right is not None and a.hand_right is None

    def elevation(rig: RigMeasurements, wrist_x: float, wrist_z: float) -> float:
        return float(np.rad2deg(np.arctan2(wrist_z - rig.shoulder_left[2], wrist_x - rig.shoulder_left[0])))

    cesium = _node_positions(_read_glb(RIGS / "cesium_man" / "CesiumMan.glb")[0])["Skeleton_arm_joint_L__2_"]
    robot = _bind_positions(*_read_glb(RIGS / "robot_expressive" / "RobotExpressive.glb"))["Palm2.L"]
    assert -35.0 < elevation(a, cesium[0], cesium[2]) < -20.0  # A-pose
    assert abs(elevation(t, robot[0], robot[2])) < 3.0  # T-pose


@pytest.mark.parametrize(("change", "words"), [
    ({"upper_arm_left": 0.0}, "upper_arm_left must be a positive length"),
    ({"forearm_right": -1.0}, "forearm_right must be a positive length"),
    ({"neck": [0.0, float("nan"), 1.0]}, "neck has non-finite"),
    ({"shoulder_left": [-0.2, 0.0, 1.0]}, "left shoulder must have the larger X"),
    ({"head": [0.0, 0.0, 0.0]}, "head must be above the neck"),
    ({"elbow": [0.0, 0.0, 0.0]}, "unknown keys ['elbow']"),
])
def test_bad_rig_measurements_are_named(change, words):
    """A non-positive length, a NaN, swapped sides, a head below the neck or an unknown key raises KeypointError."""
    d = a_pose_rig().to_dict()
    d.update(change)
    with pytest.raises(KeypointError) as err:
        RigMeasurements.from_dict(d)
    assert words in str(err.value)


# ---------------------------------------------------------------------------------------------------------------
# Scaling and arms


def test_scale_maps_shoulder_width_and_neck_onto_the_rig():
    """The take's median shoulder width becomes the rig's, the 2-D neck lands on the rig's neck, image y maps to −Z."""
    kp = synthetic_keypoints()
    rig = a_pose_rig()
    pm = fit_plane_map(kp, rig)
    xz = pm.to_plane(kp)
    width = np.median(np.linalg.norm(xz[:, L_SHOULDER] - xz[:, R_SHOULDER], axis=-1))
    assert width == pytest.approx(rig.shoulder_width, rel=1e-12)
    assert pm.to_plane(np.zeros(2)) == pytest.approx([rig.neck[0], rig.neck[2]])
    assert np.all(xz[:, L_WRIST, 1] < rig.neck[2])  # the wrists hang below the neck
    assert np.all(xz[:, L_SHOULDER, 0] > xz[:, R_SHOULDER, 0])  # the left shoulder is on +X


@pytest.mark.parametrize("take", TAKES)
@pytest.mark.parametrize("rig", sorted(RIG_MAKERS))
def test_segment_lengths_are_exact_every_frame(take, rig):
    """Upper arm and forearm keep the rig's lengths to 1e-9 (relative) in every frame, on both rigs and all takes."""
    out = lifted(take, rig)
    r = RIG_MAKERS[rig]()
    upper = np.linalg.norm(out.elbow - out.shoulder, axis=-1) / r.upper_arms
    fore = np.linalg.norm(out.wrist - out.elbow, axis=-1) / r.forearms
    assert np.abs(upper - 1.0).max() < 1e-9 and np.abs(fore - 1.0).max() < 1e-9


def test_proportional_arms_also_keep_exact_lengths():
    """The proportional arm mode keeps the rig's lengths exactly too and clamps only the longest few frames."""
    out = lifted("demo", "t_pose", arm_mode="proportional")
    r = t_pose_rig()
    assert np.abs(np.linalg.norm(out.elbow - out.shoulder, axis=-1) / r.upper_arms - 1.0).max() < 1e-9
    assert np.abs(np.linalg.norm(out.wrist - out.elbow, axis=-1) / r.forearms - 1.0).max() < 1e-9
    assert out.clamped_frames["upper_arm.R"] <= 0.03 * out.num_frames
    assert lifted("demo", "t_pose", arm_mode="positions").clamped_frames["upper_arm.R"] == out.num_frames


def test_wrist_projection_matches_the_scaled_keypoints_when_reachable():
    """Where no segment is clamped, the elbow and wrist targets project onto the scaled keypoints plus the anchor."""
    kp = synthetic_keypoints()
    rig = a_pose_rig()
    out = lifted("synthetic", "a_pose", smoothing=0.0, arm_mode="positions")
    xz = fit_plane_map(kp, rig).to_plane(kp)
    anchor = np.array([out.info["anchor"]["right"], out.info["anchor"]["left"]])  # (2, 2)
    assert sum(out.clamped_frames[k] for k in ("upper_arm.R", "forearm.R", "upper_arm.L", "forearm.L")) == 0
    for side, (elbow, wrist) in enumerate(((R_ELBOW, R_WRIST), (L_ELBOW, L_WRIST))):
        assert np.abs(out.wrist[:, side][:, [0, 2]] - (xz[:, wrist] + anchor[side])).max() < 1e-9
        assert np.abs(out.elbow[:, side][:, [0, 2]] - (xz[:, elbow] + anchor[side])).max() < 1e-9
    # the anchor puts the mean shoulder on the rig's shoulder joint
    assert out.shoulder.mean(axis=0) == pytest.approx(rig.shoulders, abs=1e-12)


def test_clamped_frames_are_counted_and_lie_in_the_image_plane():
    """A rig with short upper arms clamps exactly the frames whose scaled 2-D upper arm is too long, at zero depth."""
    kp = synthetic_keypoints()
    rig = t_pose_rig()
    out = lift_take(kp, 15.0, rig, smoothing=0.0, arm_mode="positions")
    xz = fit_plane_map(kp, rig).to_plane(kp)
    too_long = np.linalg.norm(xz[:, 2] - xz[:, 1], axis=-1) > rig.upper_arm_right
    assert out.clamped_frames["upper_arm.R"] == int(too_long.sum()) > 0
    assert np.abs(out.elbow[too_long, 0, 1] - out.shoulder[too_long, 0, 1]).max() < 1e-12


@pytest.mark.parametrize("take", TAKES)
def test_hands_are_in_front_where_the_depth_is_ambiguous(take):
    """No wrist target lies behind the shoulder plane (+Y) on any real take, including the signer's raised hands."""
    runs = [lifted(take, rig) for rig in RIG_MAKERS]
    if take == "demo":  # the noisiest motion, also in the other arm mode
        runs += [lifted(take, rig, arm_mode="proportional") for rig in RIG_MAKERS]
    for out in runs:
        assert np.all(out.wrist[..., 1] <= out.shoulder[..., 1] + 1e-12)
        assert np.all(out.arm_depth_sign[..., 1][out.wrist[..., 1] < out.elbow[..., 1]] == 1)


def test_depth_signs_change_only_where_the_segment_reaches_full_length():
    """On a rig whose upper arm equals the take's median 2-D length, signs flip only where the depth is near zero."""
    kp = demo_keypoints()
    base = a_pose_rig()
    pm = fit_plane_map(kp, base)
    median_len = [np.median(np.linalg.norm(pm.vectors(kp[:, e] - kp[:, s]), axis=-1)) for s, e in ((1, 2), (4, 5))]
    d = base.to_dict()
    d["upper_arm_right"], d["upper_arm_left"] = median_len
    rig = RigMeasurements.from_dict(d)
    out = lift_take(kp, 15.0, rig, arm_mode="positions")  # the depth from bone lengths, whatever auto would pick
    depth = np.abs(out.elbow[..., 1] - out.shoulder[..., 1])  # (F, 2)
    for side in range(2):
        assert 0 < out.clamped_frames[("upper_arm.R", "upper_arm.L")[side]] < out.num_frames
        sign = out.arm_depth_sign[:, side, 0]
        flips = np.flatnonzero(sign[1:] != sign[:-1]) + 1
        near = np.minimum(depth[flips, side], depth[flips - 1, side]) <= FLIP_DEPTH * rig.upper_arms[side] + 1e-12
        assert near.all()


@pytest.mark.parametrize("take", TAKES)
def test_pole_targets_sit_one_upper_arm_from_the_elbow_off_the_arm_line(take):
    """Pole targets are one upper-arm length from the elbow and perpendicular to the shoulder-wrist line."""
    for rig in RIG_MAKERS:
        out = lifted(take, rig)
        r = RIG_MAKERS[rig]()
        d = out.elbow_pole - out.elbow
        assert np.abs(np.linalg.norm(d, axis=-1) / r.upper_arms - 1.0).max() < 1e-9
        arm = out.wrist - out.shoulder
        arm /= np.linalg.norm(arm, axis=-1, keepdims=True)
        assert np.abs(np.sum(d * arm, axis=-1) / r.upper_arms).max() < 1e-9


@pytest.mark.parametrize("take", ["synthetic", "openpose"])
def test_pole_targets_turn_smoothly_on_human_motion(take):
    """On human motion (benchmark speaker, real signer) the pole direction turns by under 20° per frame."""
    for rig in RIG_MAKERS:
        d = lifted(take, rig).elbow_pole - lifted(take, rig).elbow
        u = d / np.linalg.norm(d, axis=-1, keepdims=True)
        turn = np.rad2deg(np.arccos(np.clip(np.sum(u[1:] * u[:-1], axis=-1), -1.0, 1.0)))
        assert turn.max() < 20.0


def test_straight_arms_get_the_default_pole():
    """Arms hanging straight down (clamped, so exactly straight) get poles behind and outward of the elbow."""
    kp = np.repeat(synthetic_keypoints()[:1], 3, axis=0)
    for s, e, w in ((R_SHOULDER, R_ELBOW, R_WRIST), (L_SHOULDER, L_ELBOW, L_WRIST)):
        kp[:, e] = kp[:, s] + [0.0, 2000.0]
        kp[:, w] = kp[:, e] + [0.0, 2000.0]
    out = lift_take(kp, 15.0, a_pose_rig(), arm_mode="positions")
    assert out.clamped_frames["upper_arm.R"] == out.clamped_frames["forearm.L"] == 3
    d = out.elbow_pole - out.elbow
    assert np.all(d[:, 0, 0] < 0) and np.all(d[:, 1, 0] > 0)  # outward: right side to −X, left side to +X
    assert np.all(d[..., 1] > 0) and np.abs(d[..., 2]).max() < 1e-12  # behind, and perpendicular to the arm


# ---------------------------------------------------------------------------------------------------------------
# The lifted take


def test_strength_scales_the_motion_about_the_mean_pose():
    """Strength 0 holds the mean pose in every frame; strength 2 doubles shoulder motion and head angles."""
    kp = synthetic_keypoints()
    rig = a_pose_rig()
    still = lift_take(kp, 15.0, rig, strength=0.0)
    for name in ("shoulder", "elbow", "wrist", "head_rotation", "jaw", "finger_curl"):
        track = getattr(still, name)
        assert np.abs(track - track[:1]).max() < 1e-9, name
    one = lifted("synthetic", "a_pose")
    two = lift_take(kp, 15.0, rig, strength=2.0)
    assert two.shoulder[..., [0, 2]].std(axis=0) == pytest.approx(2 * one.shoulder[..., [0, 2]].std(axis=0), rel=1e-9)
    assert np.abs(two.head_rotation - 2 * one.head_rotation).max() < 1e-9  # nothing near the limits here


def test_lifted_take_round_trips_through_npz_and_json(tmp_path):
    """Every array, the rig, the clamp counts and the info survive to_npz/from_npz and to_dict/JSON/from_dict."""
    out = lifted("demo", "a_pose")
    back_npz = LiftedTake.from_npz(out.to_npz(tmp_path / "demo.lift.npz"))
    back_json = LiftedTake.from_dict(json.loads(json.dumps(out.to_dict())))
    for back in (back_npz, back_json):
        for name in ("shoulder", "elbow", "wrist", "elbow_pole", "head_rotation", "head_quaternion", "jaw",
                     "finger_curl", "eyelids", "brows", "arm_depth_sign"):
            assert np.array_equal(getattr(back, name), getattr(out, name)), name
        assert back.rig == out.rig and back.clamped_frames == out.clamped_frames and back.fps == out.fps
    assert back_npz.info == out.info


def test_lifted_take_reports_its_conventions_and_shapes():
    """A lifted take has the documented shapes, unit quaternions that never switch hemisphere, and a neutral head."""
    out = lifted("demo", "a_pose")
    out.check()
    n = out.num_frames
    assert out.finger_curl.shape == (n, 2, 5, 3) and out.head_quaternion.shape == (n, 4)
    assert np.abs(np.linalg.norm(out.head_quaternion, axis=-1) - 1.0).max() < 1e-12
    assert np.all(np.sum(out.head_quaternion[1:] * out.head_quaternion[:-1], axis=-1) >= 0.0)
    assert out.info["head_solver"] == "cv2" and len(out.info["neutral_head_deg"]) == 3
    assert out.duration == pytest.approx(n / 15.0)


def test_resampling_15_to_24_fps_keeps_duration_endpoints_and_lengths():
    """Resampling to 24 fps gives round(duration·24) frames, the same first and last pose, exact arm lengths."""
    for take in ("synthetic", "demo"):
        src = lifted(take, "a_pose")
        out = resample(src, 15.0, 24.0)
        assert out.num_frames == round(src.duration * 24.0) and out.fps == 24.0
        assert out.duration == pytest.approx(src.duration, abs=0.5 / 24.0)
        for name in ("shoulder", "elbow", "wrist", "elbow_pole", "head_quaternion", "jaw", "finger_curl", "eyelids"):
            a, b = getattr(out, name), getattr(src, name)
            assert np.abs(a[0] - b[0]).max() < 1e-12 and np.abs(a[-1] - b[-1]).max() < 1e-12, name
        assert np.abs(np.linalg.norm(out.head_quaternion, axis=-1) - 1.0).max() < 1e-12
        r = a_pose_rig()
        assert np.abs(np.linalg.norm(out.elbow - out.shoulder, axis=-1) / r.upper_arms - 1.0).max() < 1e-9
        assert np.abs(np.linalg.norm(out.wrist - out.elbow, axis=-1) / r.forearms - 1.0).max() < 1e-9
        # a frame that falls on a source frame equals it (24 fps frame 8 = 15 fps frame 5)
        assert np.abs(out.wrist[8] - src.wrist[5]).max() < 1e-12
        # Euler angles are re-derived from the slerped quaternions
        assert np.abs(out.head_rotation[8] - src.head_rotation[5]).max() < 1e-9


def test_resampling_rejects_a_wrong_source_rate():
    """Resampling with a from_fps that is not the take's, or a non-positive to_fps, raises KeypointError."""
    src = lifted("synthetic", "a_pose")
    with pytest.raises(KeypointError, match="does not match"):
        resample(src, 24.0, 30.0)
    with pytest.raises(KeypointError, match="to_fps must be positive"):
        resample(src, None, 0.0)


# ---------------------------------------------------------------------------------------------------------------
# Bad input and missing points


def _bad(kind: str):
    kp = synthetic_keypoints()
    rig = a_pose_rig()
    if kind == "shape":
        return (kp[:, :120], 15.0, rig), {}, "expected shape (frames >= 1, 121, 2)"
    if kind == "empty":
        return (kp[:0], 15.0, rig), {}, "expected shape (frames >= 1, 121, 2)"
    if kind == "nan":
        bad = kp.copy()
        bad[3, 39, 1] = np.nan
        return (bad, 15.0, rig), {}, "first at frame 3, point 39 (face-70 #30)"
    if kind == "fps0":
        return (kp, 0.0, rig), {}, "fps must be positive"
    if kind == "fps_nan":
        return (kp, float("nan"), rig), {}, "fps must be positive"
    if kind == "smoothing":
        return (kp, 15.0, rig), {"smoothing": 1.5}, "smoothing must be in [0, 1]"
    if kind == "strength":
        return (kp, 15.0, rig), {"strength": -1.0}, "strength must be finite and >= 0"
    if kind == "valid":
        return (kp, 15.0, rig), {"valid": np.ones((60, 120))}, "valid: expected shape (60, 121)"
    if kind == "rig":
        return (kp, 15.0, rig.to_dict()), {}, "rig must be a RigMeasurements"
    if kind == "arm_mode":
        return (kp, 15.0, rig), {"arm_mode": "ik"}, "arm mode must be one of"
    if kind == "collapsed":
        flat = kp.copy()
        flat[:, 4] = flat[:, 1]
        return (flat, 15.0, rig), {}, "median shoulder width is 0.0 px"
    valid = np.ones((60, 121))
    valid[:, 39] = 0
    return (kp, 15.0, rig), {"valid": valid}, "point 39 (face-70 #30) is missing in every frame"


@pytest.mark.parametrize("kind", ["shape", "empty", "nan", "fps0", "fps_nan", "smoothing", "strength", "valid",
                                  "rig", "arm_mode", "collapsed", "never_valid"])
def test_bad_input_raises_a_keypoint_error_naming_the_problem(kind):
    """Bad shapes, NaNs, rates, settings, a non-rig, collapsed shoulders or a lost point raise KeypointError."""
    args, kwargs, words = _bad(kind)
    with pytest.raises(KeypointError) as err:
        lift_take(*args, **kwargs)
    assert words in str(err.value)


def test_missing_points_are_filled_from_their_confidence():
    """The signer's undetected left wrist and hand (OpenPose zeros) are interpolated and reported, not lifted."""
    kp, conf, _fps = openpose_take()
    out = lifted("openpose", "a_pose", arm_mode="positions")
    missing = conf[:, L_WRIST] <= 0
    assert 0 < missing.sum() < len(kp) and out.info["missing_points"] == int((conf <= 0).sum())
    assert out.info["missing_hand_frames"] == {"right": 0, "left": 0}  # filled from the frames that saw it
    seen_z, filled_z = out.wrist[~missing, 1, 2], out.wrist[missing, 1, 2]
    assert np.all((filled_z > seen_z.min() - 0.02) & (filled_z < seen_z.max() + 0.02))  # metres: where it was seen
    # the zeros taken at face value: the image corner, above the head
    raw = lift_take(kp, 24.0, a_pose_rig(), arm_mode="positions")
    assert np.all(raw.wrist[missing, 1, 2] > out.wrist[:, 1, 2].max())
    assert np.all(np.isfinite(out.finger_curl))


def test_lifting_runs_without_scipy_or_cv2(tmp_path):
    """With scipy and cv2 unimportable (as in Blender's Python), lift_take runs on numpy alone with the same result."""
    kp = synthetic_keypoints()
    np.save(tmp_path / "kp.npy", kp)
    (tmp_path / "rig.json").write_text(json.dumps(a_pose_rig().to_dict()))
    code = (
        "import sys, json, numpy as np\n"
        "for m in ('scipy', 'cv2'): sys.modules[m] = None\n"
        "from sdt_core.lifting import lift_take, RigMeasurements\n"
        f"d = r'{tmp_path}'\n"
        "rig = RigMeasurements.from_dict(json.load(open(d + '/rig.json')))\n"
        "out = lift_take(np.load(d + '/kp.npy'), 15.0, rig)\n"
        "out.to_npz(d + '/out.npz')\n"
        "assert not [m for m in ('scipy', 'cv2', 'bpy', 'mathutils') if sys.modules.get(m)]\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
    out = LiftedTake.from_npz(tmp_path / "out.npz")
    ref = lift_take(kp, 15.0, a_pose_rig(), head_method="numpy")
    assert out.info["head_solver"] == "numpy"
    for name in ("shoulder", "elbow", "wrist", "head_rotation", "jaw", "finger_curl"):
        assert np.abs(getattr(out, name) - getattr(ref, name)).max() < 1e-9, name


def test_a_take_file_is_lifted_to_the_scene_rate(tmp_path):
    """lift_take_file reads a take file and a rig dict, and writes tracks at the scene's 24 fps that load back."""
    from sdt_core.formats.take_file import Take, save_take
    from sdt_core.lifting import lift_take_file, load_lifted

    take = Take(keypoints=synthetic_keypoints(), fps=15.0, template=np.zeros(0), template_info={}, model_id="m",
                audio_sha256="", audio_name="arctic_a0007.wav", duration=4.0)
    path = save_take(take, tmp_path / "a0007.take.npz")
    out = load_lifted(lift_take_file(path, a_pose_rig().to_dict(), tmp_path / "a0007.lifted.npz", fps=24.0))
    assert out.fps == 24.0 and out.num_frames == 96 and out.rig == a_pose_rig()
    assert out.info["audio_name"] == "arctic_a0007.wav" and out.info["resampled_from"] == {"fps": 15.0, "frames": 60}
