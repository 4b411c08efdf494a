"""Upper-body lean and twist (sdt_core.lifting.torso) and posing the chain (sdt_core.lifting.posing), no Blender."""

from __future__ import annotations

import numpy as np
import pytest

from sdt_core.keypoints import L_SHOULDER, R_SHOULDER
from sdt_core.lifting import lift_take, resample
from sdt_core.lifting.posing import (
    CLAVICLE_LIMIT_DEG,
    NECK_SHARE,
    RestBone,
    pose_upper_body,
    quat_conj,
    quat_mul,
    quat_rotate,
    swing,
)
from sdt_core.lifting.rotations import euler_to_matrix, euler_to_quaternion, quaternion_to_matrix
from sdt_core.lifting.smoothing import smooth_seconds
from sdt_core.lifting.torso import NECK_DEPTH, ROLL_SHARE, TORSO_LIMITS_DEG, TORSO_SIGMA_S, torso_angles
from tests.core.lifting.test_take import a_pose_rig, lifted, synthetic_keypoints

FPS = 30.0
WIDTH = 200.0  # px between the shoulders


def _posed_shoulders(ypr: np.ndarray, neck_height: float = 0.0) -> np.ndarray:
    """Keypoints of the synthetic speaker whose shoulders follow a rigid chest turned by ``ypr (F, 3)``.

    The chest triangle: shoulders at ±WIDTH/2 on X, the 2-D neck NECK_DEPTH·WIDTH in front (−Y) and
    ``neck_height`` px above (Z) the shoulder midpoint; orthographic camera (image x = X, y = −Z), neck-relative.
    """
    base = synthetic_keypoints()
    n = len(ypr)
    kp = np.repeat(base[:1], n, axis=0).copy()
    r = euler_to_matrix(ypr)  # (F, 3, 3)
    pts = np.array([[-WIDTH / 2, 0.0, 0.0], [WIDTH / 2, 0.0, 0.0], [0.0, -NECK_DEPTH * WIDTH, neck_height]])
    world = np.einsum("fij,kj->fki", r, pts)  # (F, 3, 3): right shoulder, left shoulder, neck
    image = np.stack([world[..., 0], -world[..., 2]], axis=-1)
    image -= image[:, 2:3]
    kp[:, R_SHOULDER], kp[:, L_SHOULDER] = image[:, 0], image[:, 1]
    return kp


def _wave(n: int, amp_deg: tuple[float, float, float]) -> np.ndarray:
    t = np.arange(n) / FPS
    phases = (0.0, 1.3, 2.1)
    return np.stack([np.deg2rad(a) * np.sin(2 * np.pi * 0.2 * t + p) for a, p in zip(amp_deg, phases, strict=True)],
                    axis=-1)


def test_a_rigid_chest_turn_is_recovered_from_the_shoulders():
    """Yaw and pitch come back to 0.3 deg and roll at its share, after the documented trunk smoothing."""
    truth = _wave(300, (8.0, 6.0, 6.0))  # 10 s: two periods, so the median is the neutral pose
    got = torso_angles(_posed_shoulders(truth), FPS)
    want = smooth_seconds(truth, FPS, TORSO_SIGMA_S)
    want[:, 2] *= ROLL_SHARE
    want -= np.median(want, axis=0)
    assert np.rad2deg(np.abs(got - want).max(axis=0)).max() < 0.3


def test_a_roll_does_not_read_as_a_twist_when_the_neck_sits_above_the_shoulder_line():
    """With the 2-D neck above the shoulders, a pure roll tilts the shoulder line only: yaw and pitch stay 0."""
    truth = _wave(300, (0.0, 0.0, 10.0))
    got = torso_angles(_posed_shoulders(truth, neck_height=0.15 * WIDTH), FPS)
    assert np.rad2deg(np.abs(got[:, :2]).max()) < 0.1
    assert np.rad2deg(np.ptp(got[:, 2])) > 8.0  # ±10 deg at half share, slightly smoothed


def test_a_static_take_has_no_lean_and_strength_zero_holds_it():
    """Constant shoulders give exactly zero angles; strength 0 keeps the trunk at its neutral pose."""
    kp = np.repeat(synthetic_keypoints()[:1], 40, axis=0)
    assert np.array_equal(torso_angles(kp, FPS), np.zeros((40, 3)))
    still = lift_take(synthetic_keypoints(), 15.0, a_pose_rig(), strength=0.0)
    assert np.abs(still.torso_rotation).max() == 0.0
    assert np.abs(still.torso_quaternion - [1.0, 0.0, 0.0, 0.0]).max() < 1e-12


def test_the_lean_is_clamped_to_its_limits_and_counted():
    """A 40 deg twist is held at the yaw limit, the frames are counted, and the quaternion matches the angles."""
    truth = np.zeros((90, 3))
    truth[30:60, 0] = np.deg2rad(40.0)
    kp = _posed_shoulders(truth)
    out = lift_take(kp, FPS, a_pose_rig(), smoothing=0.0)
    lim = np.deg2rad(TORSO_LIMITS_DEG)
    assert np.all(np.abs(out.torso_rotation) <= lim + 1e-12)
    assert out.clamped_frames["torso.yaw"] > 20
    assert np.abs(quaternion_to_matrix(out.torso_quaternion) - euler_to_matrix(out.torso_rotation)).max() < 1e-9


def test_real_takes_lean_within_the_limits_and_resample():
    """The demo take leans and twists by a few degrees inside the limits; resampling keeps the first frame."""
    out = lifted("demo", "a_pose")
    span = np.rad2deg(np.ptp(out.torso_rotation, axis=0))
    assert np.all(span > 0.3) and np.all(span < 2 * np.array(TORSO_LIMITS_DEG))
    res = resample(out, 15.0, 24.0)
    assert res.torso_quaternion.shape == (res.num_frames, 4)
    assert np.abs(res.torso_rotation[0] - out.torso_rotation[0]).max() < 1e-9


# ---------------------------------------------------------------------------------------------------------------
# Posing the chain


def test_quaternion_helpers_agree_with_rotation_matrices():
    """quat_mul composes like matrices and quat_rotate rotates like the matrix of the quaternion."""
    rng = np.random.default_rng(0)
    a, b = (euler_to_quaternion(rng.uniform(-1, 1, (5, 3))) for _ in range(2))
    v = rng.normal(size=(5, 3))
    ab = quaternion_to_matrix(a) @ quaternion_to_matrix(b)
    assert np.abs(quaternion_to_matrix(quat_mul(a, b)) - ab).max() < 1e-12
    assert np.abs(quat_rotate(a, v) - np.einsum("fij,fj->fi", quaternion_to_matrix(a), v)).max() < 1e-12


def test_swing_points_one_direction_at_another_within_its_limit():
    """A small swing lands exactly; a large one stops at the limit, in the same plane."""
    u = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    v = np.array([[1.0, 0.0, 0.1], [0.0, 0.0, 1.0]])
    q = swing(u, v, np.deg2rad(20.0))
    got = quat_rotate(q, u)
    assert np.abs(got[0] - v[0] / np.linalg.norm(v[0])).max() < 1e-12
    assert np.rad2deg(np.arccos(got[1, 0])) == pytest.approx(20.0) and abs(got[1, 1]) < 1e-12


def _chain() -> dict[str, RestBone]:
    """The default character's upper-body chain: rest heads (m) and rest rotations of its bones (docs/rigs.md)."""
    rot = {role: euler_to_quaternion(np.array([[0.0, 0.2 * i, 0.1 * i]]))[0] for i, role in enumerate(
        ("spine", "chest", "neck", "head", "shoulder.R", "shoulder.L", "upper_arm.R", "upper_arm.L"))}
    heads = {"spine": (0, 0, 1.06), "chest": (0, 0, 1.22), "neck": (0, 0, 1.44), "head": (0, -0.005, 1.56),
             "shoulder.L": (0.02, -0.02, 1.41), "upper_arm.L": (0.175, 0.005, 1.42),
             "shoulder.R": (-0.02, -0.02, 1.41), "upper_arm.R": (-0.175, 0.005, 1.42)}
    parents = {"spine": None, "chest": "spine", "neck": "chest", "head": "neck", "shoulder.L": "chest",
               "shoulder.R": "chest", "upper_arm.L": "shoulder.L", "upper_arm.R": "shoulder.R"}
    return {r: RestBone(np.array(heads[r], float), rot[r], parents[r]) for r in heads}


def _fk(rest: dict[str, RestBone], local: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """World turns from local rotations, as Blender composes them (undriven bones keep their parent's turn)."""
    world: dict[str, np.ndarray] = {}
    for role, bone in rest.items():
        parent = world[bone.parent] if bone.parent else np.tile([1.0, 0, 0, 0], (n, 1))
        lq = local.get(role, np.tile([1.0, 0, 0, 0], (n, 1)))
        world[role] = quat_mul(parent, quat_mul(quat_mul(bone.rotation, lq), quat_conj(bone.rotation)))
    return world


def test_the_chain_puts_chest_and_head_on_their_turns_and_the_upper_arms_on_the_shoulders():
    """Keyed local rotations compose to the torso turn at the chest, the head turn at the head (the neck at its
    share), and bring the upper-arm heads onto the lifted shoulders far closer than the rest pose does."""
    rest = _chain()
    n = 50
    torso = euler_to_quaternion(_wave(n, (10.0, 6.0, 5.0)))
    head = euler_to_quaternion(_wave(n, (20.0, -10.0, 8.0)))
    sh_rest = np.array([rest["upper_arm.R"].head, rest["upper_arm.L"].head])
    shrug = np.zeros((n, 2, 3))
    shrug[:, :, 2] = 0.012 * np.sin(np.linspace(0, 6, n))[:, None] * np.array([1.0, -1.0])
    # the lifted shoulders: where the leaning chest carries them, plus a shrug of the clavicles
    chest_h = np.array(rest["chest"].head)
    spine_q = pose_upper_body(rest, head, torso, None).world["spine"]
    chest_pos = rest["spine"].head + quat_rotate(spine_q, chest_h - rest["spine"].head)
    carried = np.stack([chest_pos + quat_rotate(torso, s - chest_h) for s in sh_rest], axis=1)
    lifted_sh = carried + shrug
    pose = pose_upper_body(rest, head, torso, lifted_sh)
    world = _fk(rest, pose.local, n)
    angle = lambda a, b: np.rad2deg(2 * np.arccos(np.clip(np.abs(np.sum(a * b, -1)), 0, 1)))  # noqa: E731
    assert angle(world["chest"], torso).max() < 1e-6
    assert angle(world["head"], head).max() < 1e-6
    neck_angle = np.rad2deg(2 * np.arccos(np.abs(world["neck"][:, 0])))
    assert np.abs(neck_angle - NECK_SHARE * np.rad2deg(2 * np.arccos(np.abs(head[:, 0])))).max() < 1e-6
    before = np.linalg.norm(sh_rest[None] - lifted_sh, axis=-1)
    assert before.max() > 0.03  # the lean alone moves the shoulders by centimetres
    assert pose.shoulder_residual.max() < 0.1 * before.max()
    assert pose.shoulder_residual.max() < 0.002  # 2 mm: the clavicle's length cannot follow a radial shift


def test_the_clavicle_swing_respects_its_limit():
    """A shoulder target far above the rest is reached only up to the clavicle limit."""
    rest = _chain()
    n = 3
    target = np.tile(np.array([rest["upper_arm.R"].head, rest["upper_arm.L"].head]), (n, 1, 1))
    target[:, :, 2] += 0.5
    pose = pose_upper_body(rest, np.tile([1.0, 0, 0, 0], (n, 1)), None, target)
    for role in ("shoulder.R", "shoulder.L"):
        q = pose.world[role]
        assert np.rad2deg(2 * np.arccos(np.clip(q[:, 0], -1, 1))) == pytest.approx(CLAVICLE_LIMIT_DEG)
    assert "spine" not in pose.local and "chest" not in pose.local  # no torso turn: the trunk is not keyed
