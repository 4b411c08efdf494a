import numpy as np
import pytest

from sdt_core import keypoints as kp
from sdt_core.data import SPEAKER_STATS
from sdt_core.errors import KeypointError
from tests.conftest import REFERENCE


def test_layout_tables_cover_121_points_once():
    """Body, face and hands partition the 121 indices, and the lip and head roots sit where the digest says."""
    parts = kp.BODY + kp.FACE + kp.LEFT_HAND + kp.RIGHT_HAND
    assert sorted(parts) == list(range(121))
    assert (kp.HEAD_ROOT, kp.UPPER_LIP_INNER, kp.LOWER_LIP_INNER) == (39, 71, 75)
    assert len(kp.FROM_137) == 121
    assert kp.OPENPOSE_NECK not in kp.FROM_137


def test_limbs_are_valid_pairs():
    """Every drawing limb joins two distinct points of the layout, with 20 finger bones per hand."""
    for a, b in kp.LIMBS:
        assert 0 <= a < 121 and 0 <= b < 121 and a != b
    assert len(kp.LEFT_HAND_LIMBS) == len(kp.RIGHT_HAND_LIMBS) == 20
    assert len(set(kp.LIMBS)) == len(kp.LIMBS)


def test_from_openpose137_on_a_real_frame():
    """137 -> 121 makes every point neck-relative and keeps nose, shoulders and hands in order."""
    rng = np.random.default_rng(0)
    frame = rng.uniform(100, 900, size=(137, 3))
    out = kp.from_openpose137(frame)
    assert out.shape == (121, 2)
    np.testing.assert_allclose(out[kp.R_SHOULDER], frame[2, :2] - frame[1, :2])
    np.testing.assert_allclose(out[kp.L_WRIST], frame[7, :2] - frame[1, :2])
    np.testing.assert_allclose(out[kp.FACE_OFFSET + 30], frame[25 + 30, :2] - frame[1, :2])
    np.testing.assert_allclose(out[kp.RIGHT_HAND_OFFSET], frame[116, :2] - frame[1, :2])


def test_hierarchy_round_trip_and_roots():
    """to_global inverts to_hierarchical, the roots stay neck-relative and children become root-relative."""
    poses = np.random.default_rng(1).normal(size=(5, 121, 2)) * 100
    parted = kp.to_hierarchical(poses)
    np.testing.assert_allclose(kp.to_global(parted), poses, atol=1e-12)
    np.testing.assert_array_equal(parted[:, [39, 6, 3]], poses[:, [39, 6, 3]])
    np.testing.assert_allclose(parted[:, 80], poses[:, 80] - poses[:, 6])
    np.testing.assert_allclose(parted[:, 101], poses[:, 101] - poses[:, 3])
    np.testing.assert_allclose(parted[:, 71], poses[:, 71] - poses[:, 39])


def test_denormalise_reproduces_reference_final_coordinates():
    """Oliver's statistics turn the reference generator output into its final pixel coordinates exactly."""
    mean = np.load(REFERENCE / "oliver_parted_mean.npy")
    std = np.load(REFERENCE / "oliver_parted_std.npy")
    stats = kp.SpeakerStats.from_flat(mean, std, 0.9549234615419752)
    gen = np.load(REFERENCE / "expected_gen_clip0_row0.npy")  # (1, 64, 2, 121)
    expected = np.load(REFERENCE / "expected_final_clip0_row0_oliver.npy")
    out = stats.denormalise(kp.coords_to_points(gen))
    np.testing.assert_allclose(kp.points_to_coords(out), expected, rtol=0, atol=1e-9)


def test_shipped_stats_match_reference_oliver_and_normalise_inverts():
    """The shipped statistics table holds Oliver's numbers, and normalise is the inverse of denormalise."""
    stats = kp.load_reference_speaker_stats(SPEAKER_STATS, "oliver")
    np.testing.assert_array_equal(stats.mean.T.reshape(-1), np.load(REFERENCE / "oliver_parted_mean.npy"))
    assert stats.scale_factor == pytest.approx(0.9549234615419752)
    poses = stats.denormalise(np.random.default_rng(2).normal(size=(3, 121, 2)))
    back = stats.denormalise(stats.normalise(poses / stats.scale_factor))
    np.testing.assert_allclose(back, poses, atol=1e-9)
    # the mean pose at the common scale has the reference's ~316 px shoulder width
    width = kp.shoulder_width(stats.denormalise(np.zeros((121, 2))))
    assert width == pytest.approx(kp.REFERENCE_SHOULDER_WIDTH_PX, rel=1e-3)


def test_global_table_loads_for_every_speaker():
    """Every speaker of both reference tables loads, with positive std and scale."""
    import json

    tables = json.loads(SPEAKER_STATS.read_text())
    for table, hier in (("SPEAKERS_STAT_121", False), ("SPEAKERS_STAT_121_parted", True)):
        for name in tables[table]:
            stats = kp.load_reference_speaker_stats(SPEAKER_STATS, name, hierarchical=hier)
            assert stats.hierarchical is hier and (stats.std > 0).all()


def test_bad_shapes_and_unknown_speaker_are_named():
    """Wrong array shapes and an unknown speaker raise KeypointError naming what was expected."""
    with pytest.raises(KeypointError, match=r"\(\.\.\., 137, 2\|3\)"):
        kp.from_openpose137(np.zeros((10, 121, 2)))
    with pytest.raises(KeypointError, match="121, 2"):
        kp.to_global(np.zeros((4, 2, 121)))
    with pytest.raises(KeypointError, match=r"'nobody'.*known"):
        kp.load_reference_speaker_stats(SPEAKER_STATS, "nobody")
    with pytest.raises(KeypointError, match="242 values"):
        kp.SpeakerStats.from_flat(np.zeros(10), np.ones(10), 1.0)
