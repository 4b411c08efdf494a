"""Head rotation, jaw, eyelids and brows from the face points, on real faces and on projected head turns."""

from __future__ import annotations

import numpy as np
import pytest

from sdt_core.keypoints import FACE_OFFSET, LOWER_LIP_INNER, UPPER_LIP_INNER, lip_opening
from sdt_core.lifting import estimate_head_pose, euler_to_matrix, lift_take, matrix_to_euler, project_face
from sdt_core.lifting.face import JAW_MAX_DEG, brow_raise, eye_closure
from sdt_core.lifting.head import CAMERA_DISTANCE, FIT_POINTS, HEAD_LIMITS_DEG, relative_rotation
from sdt_core.lifting.rotations import (
    euler_to_quaternion,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rodrigues,
    slerp,
)
from tests.core.lifting.test_take import TAKES, a_pose_rig, lifted, synthetic_keypoints

# ---------------------------------------------------------------------------------------------------------------
# Rotation conventions


def test_euler_convention_matches_the_documented_rig_axes():
    """Positive yaw turns the face (−Y) toward +X, positive pitch tips it down, positive roll tilts the top to +X."""
    face, up = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    turn = np.deg2rad(30.0)
    assert euler_to_matrix(np.array([turn, 0, 0])) @ face == pytest.approx([np.sin(turn), -np.cos(turn), 0])
    assert euler_to_matrix(np.array([0, turn, 0])) @ face == pytest.approx([0, -np.cos(turn), -np.sin(turn)])
    assert euler_to_matrix(np.array([0, 0, turn])) @ up == pytest.approx([np.sin(turn), 0, np.cos(turn)])
    e = np.deg2rad([20.0, -10.0, 5.0])
    rz, rx, ry = (euler_to_matrix(np.array(v)) for v in ([e[0], 0, 0], [0, e[1], 0], [0, 0, e[2]]))
    assert np.allclose(euler_to_matrix(e), rz @ rx @ ry)


def test_rotation_conversions_round_trip():
    """Euler angles, matrices and quaternions convert into one another without loss, and slerp stays unit length."""
    rng = np.random.default_rng(0)
    e = rng.uniform(-1.4, 1.4, (500, 3))
    r = euler_to_matrix(e)
    assert np.abs(matrix_to_euler(r) - e).max() < 1e-12
    q = euler_to_quaternion(e)
    assert np.abs(quaternion_to_matrix(q) - r).max() < 1e-12
    r2 = rodrigues(rng.normal(size=(500, 3)) * 2.0)  # all angles up to π and beyond
    assert np.abs(quaternion_to_matrix(matrix_to_quaternion(r2)) - r2).max() < 1e-12
    mid = slerp(q[:-1], q[1:], np.full(499, 0.3))
    assert np.abs(np.linalg.norm(mid, axis=-1) - 1.0).max() < 1e-12


# ---------------------------------------------------------------------------------------------------------------
# Head


def _turned_faces(euler_deg: np.ndarray, *, distance: float | None) -> np.ndarray:
    """A real frame of the benchmark speaker whose skull points are the template, turned by ``euler_deg (F, 3)``."""
    rot = euler_to_matrix(np.deg2rad(euler_deg))
    pts, idx = project_face(rot, 75.0, np.array([3.0, -210.0]), distance=distance)
    kp = np.repeat(synthetic_keypoints()[:1], len(rot), axis=0).copy()
    kp[:, [FACE_OFFSET + i for i in idx]] = pts
    return kp


@pytest.fixture(scope="module")
def head_turns() -> np.ndarray:
    """``(200, 3)`` yaw, pitch, roll in degrees covering ±55°, ±35°, ±30°."""
    return np.random.default_rng(1).uniform([-55, -35, -30], [55, 35, 30], (200, 3))


def test_head_turns_are_recovered_by_both_solvers(head_turns):
    """A generic face turned and projected is recovered to 0.05° by solvePnP and 1.5° by the numpy fallback."""
    kp = _turned_faces(head_turns, distance=CAMERA_DISTANCE)
    errors = {}
    for method in ("cv2", "numpy"):
        pose = estimate_head_pose(kp, method=method)
        assert pose.method == method and pose.valid.all()
        errors[method] = np.abs(np.rad2deg(matrix_to_euler(pose.rotation)) - head_turns).max(axis=0)
    assert np.all(errors["cv2"] < 0.05)
    assert np.all(errors["numpy"] < 1.5)


def test_numpy_solver_is_exact_under_orthographic_projection(head_turns):
    """Under a scaled orthographic projection the numpy solver recovers the turn to 1e-6° and the scale exactly."""
    pose = estimate_head_pose(_turned_faces(head_turns, distance=None), method="numpy")
    assert np.abs(np.rad2deg(matrix_to_euler(pose.rotation)) - head_turns).max() < 1e-6
    assert pose.scale == pytest.approx(75.0, rel=1e-9)


@pytest.mark.parametrize("take", TAKES)
def test_numpy_fallback_agrees_with_cv2_on_real_faces(take):
    """On real faces the numpy fallback's relative head angles stay within 1° of solvePnP's."""
    a = lifted(take, "a_pose")
    b = lifted(take, "a_pose", head_method="numpy")
    assert a.info["head_solver"] == "cv2" and b.info["head_solver"] == "numpy"
    assert np.rad2deg(np.abs(a.head_rotation - b.head_rotation)).max() < 1.0


def test_head_rotation_is_relative_to_the_neutral_pose():
    """A speaker who always looks 25° to the side is not turned: the neutral pose is reported and removed."""
    rng = np.random.default_rng(2)
    motion = np.zeros((61, 3))
    motion[:, 1] = 12.0 * np.sin(np.linspace(0, 4 * np.pi, 61))  # nods
    motion[:, 2] = rng.uniform(-5, 5, 61)  # roll wiggle
    motion[:, 2] -= np.median(motion[:, 2])
    neutral = euler_to_matrix(np.deg2rad([25.0, 0.0, 0.0]))
    absolute = matrix_to_euler(neutral[None] @ euler_to_matrix(np.deg2rad(motion)))
    out = lift_take(_turned_faces(np.rad2deg(absolute), distance=CAMERA_DISTANCE), 15.0, a_pose_rig(), smoothing=0)
    assert out.info["neutral_head_deg"][0] == pytest.approx(25.0, abs=0.05)
    assert np.abs(np.rad2deg(out.head_rotation) - motion).max() < 0.1


def test_head_angles_are_clamped_to_anatomical_limits():
    """Turns beyond ±70° yaw, ±45° pitch or ±40° roll are clamped to the limit and counted per axis."""
    turns = np.zeros((9, 3))
    turns[1:3, 0], turns[3:5, 1], turns[5:7, 2] = [75, -80], [50, -55], [44, -42]
    pose = estimate_head_pose(_turned_faces(turns, distance=CAMERA_DISTANCE))
    rel, _neutral = relative_rotation(pose)
    assert np.rad2deg(np.abs(rel)).max(axis=0) == pytest.approx([80, 55, 44], abs=0.2)  # recovered unclamped
    out = lift_take(_turned_faces(turns, distance=CAMERA_DISTANCE), 15.0, a_pose_rig(), smoothing=0)
    assert np.all(np.rad2deg(np.abs(out.head_rotation)) <= np.asarray(HEAD_LIMITS_DEG) + 1e-9)
    assert [out.clamped_frames[f"head.{a}"] for a in ("yaw", "pitch", "roll")] == [2, 2, 2]


def test_roll_follows_the_in_plane_tilt_of_the_benchmark_speaker():
    """The speaker's head tilts (in-plane rotations of a real face) come back as roll: r > 0.99, gain within 5 %."""
    kp = synthetic_keypoints()
    out = lifted("synthetic", "a_pose", smoothing=0.0)
    eye = kp[:, FACE_OFFSET + 45] - kp[:, FACE_OFFSET + 36]
    tilt = np.arctan2(eye[:, 1], eye[:, 0])
    tilt -= np.median(tilt)
    roll = out.head_rotation[:, 2]
    assert np.corrcoef(roll, tilt)[0, 1] > 0.99
    assert np.polyfit(tilt, roll, 1)[0] == pytest.approx(1.0, abs=0.05)


def test_opening_the_mouth_does_not_nod_the_head():
    """The jaw's points stay out of the fit: head pitch moves under 1° while the speaker's lips open by 18 px."""
    kp = synthetic_keypoints()
    assert np.ptp(lip_opening(kp)) > 15.0
    rel, _ = relative_rotation(estimate_head_pose(kp))
    assert np.rad2deg(np.ptp(rel[:, 1])) < 1.0
    with_jaw, _ = relative_rotation(estimate_head_pose(kp, points=(*FIT_POINTS, 8, 48, 54)))
    assert np.rad2deg(np.ptp(with_jaw[:, 1])) > 3.0  # what including the chin and mouth corners would do


# ---------------------------------------------------------------------------------------------------------------
# Jaw, eyelids, brows


def test_jaw_angle_follows_the_lip_opening_of_speech():
    """On the benchmark speaker's speech the jaw angle correlates with the inner-lip gap at Pearson r > 0.9."""
    out = lifted("synthetic", "a_pose")
    gap = lip_opening(synthetic_keypoints())
    assert np.corrcoef(out.jaw, gap)[0, 1] > 0.9
    assert np.corrcoef(lifted("synthetic", "a_pose", smoothing=0.0).jaw, gap)[0, 1] > 0.99
    closed = gap < 2.0  # the speaker's closed lips (1.5 px in pauses, against an 80 px eye width)
    assert closed.any() and np.all(lifted("synthetic", "a_pose", smoothing=0.0).jaw[closed] < np.deg2rad(0.1))


@pytest.mark.parametrize("take", TAKES)
def test_face_signals_stay_in_range(take):
    """Jaw stays within [0, 25°] and eyelids and brows within [0, 1] on every real take, even at strength 3."""
    for out in (lifted(take, "a_pose"), lifted(take, "a_pose", strength=3.0)):
        assert np.all((out.jaw >= 0) & (out.jaw <= np.deg2rad(JAW_MAX_DEG) + 1e-12))
        for track in (out.eyelids, out.brows):
            assert track is not None and np.all((track >= 0) & (track <= 1))
        assert np.all(np.rad2deg(np.abs(out.head_rotation)) <= np.asarray(HEAD_LIMITS_DEG) + 1e-9)


def test_eyelids_close_as_the_lids_meet():
    """Moving a real face's upper lids toward the lower lids reads as growing closure, 0 open and 1 shut."""
    kp = np.repeat(synthetic_keypoints()[:1], 11, axis=0).copy()
    amount = np.linspace(0.0, 1.0, 11)
    amount[:6] = 0.0  # open in most frames, as in a take
    for up, low in ((37, 41), (38, 40), (43, 47), (44, 46)):
        a, b = FACE_OFFSET + up, FACE_OFFSET + low
        kp[:, a] += 0.95 * amount[:, None] * (kp[:, b] - kp[:, a])
    closure = eye_closure(kp)
    assert np.all(closure[:6] == 0.0) and np.all(closure[-1] == 1.0)
    assert np.all(np.diff(closure[5:], axis=0) >= 0)


def test_brow_raise_is_measured_in_head_units():
    """Lifting a real face's brows by 0.05 head units (about 4.5 mm) reads as a raise of one half."""
    kp = np.repeat(synthetic_keypoints()[:1], 5, axis=0).copy()
    head_unit_px = estimate_head_pose(kp[:1]).scale[0]
    kp[4, FACE_OFFSET + 17 : FACE_OFFSET + 27, 1] -= 0.05 * head_unit_px
    pose = estimate_head_pose(kp)
    raise_ = brow_raise(kp, pose.scale)
    assert np.all(raise_[:4] == 0.0) and raise_[4] == pytest.approx([0.5, 0.5], abs=0.01)


def test_lip_points_are_the_inner_lip_centres():
    """The jaw reads the 121 points 71 and 75, the inner-lip centres (face-70 #62 and #66)."""
    assert (UPPER_LIP_INNER, LOWER_LIP_INNER) == (FACE_OFFSET + 62, FACE_OFFSET + 66)


def test_a_take_without_a_face_keeps_the_head_neutral():
    """With every face point collapsed (no face detected), the head stays neutral, the jaw closed, eyelids None."""
    kp = synthetic_keypoints().copy()
    kp[:, FACE_OFFSET : FACE_OFFSET + 70] = 0.0
    out = lift_take(kp, 15.0, a_pose_rig())
    assert out.eyelids is None and out.brows is None and out.info["missing_face_frames"] == len(kp)
    assert np.all(out.jaw == 0.0) and np.all(out.head_rotation == 0.0)
