import json

import numpy as np
import pytest

from sdt_core.errors import KeypointError
from sdt_core.evaluation import metrics
from sdt_core.keypoints import coords_to_points
from tests.conftest import REFERENCE

EXPECTED = json.loads((REFERENCE / "expected_metrics.json").read_text())


@pytest.fixture(scope="module")
def lip_poses():
    pred = coords_to_points(np.load(REFERENCE / "lip_pred_poses.npy"))
    gt = coords_to_points(np.load(REFERENCE / "lip_gt_poses.npy"))
    return pred, gt


def test_l2_matches_reference(lip_poses):
    """L2 per point and its mean equal the reference's values."""
    pred, gt = lip_poses
    np.testing.assert_allclose(metrics.l2_per_point(pred, gt), np.load(REFERENCE / "expected_l2_dist_per_point.npy"),
                               rtol=1e-12)
    assert metrics.l2_distance(pred, gt) == pytest.approx(EXPECTED["pose_metrics"]["L2_dist"], rel=1e-9)
    f32 = metrics.l2_distance(pred.astype(np.float32), gt.astype(np.float32))
    assert f32 == pytest.approx(EXPECTED["pose_metrics"]["L2_dist_from_float32_inputs"], rel=1e-6)


def test_lip_sync_error_matches_reference(lip_poses):
    """The normalised lip-sync error per frame and its mean equal the reference's values."""
    pred, gt = lip_poses
    np.testing.assert_allclose(metrics.lip_sync_error_per_frame(pred, gt),
                               np.load(REFERENCE / "expected_lip_sync_error_n_per_frame.npy"), rtol=1e-10, atol=1e-12)
    assert metrics.lip_sync_error(pred, gt) == pytest.approx(EXPECTED["pose_metrics"]["lip_sync_error_n"], rel=1e-9)


def test_ftd_matches_reference():
    """FTD on mu, and on [mu, logvar], equals the reference's Fréchet distances."""
    pm, gm = np.load(REFERENCE / "ftd_pred_mu.npy"), np.load(REFERENCE / "ftd_gt_mu.npy")
    pl, gl = np.load(REFERENCE / "ftd_pred_logvar.npy"), np.load(REFERENCE / "ftd_gt_logvar.npy")
    ftd = metrics.frechet_template_distance(pm, gm)
    # The trace of sqrtm(Σ1 Σ2) is good to about 1e-7 relative: scipy 1.17 rounds it differently from 1.11, and
    # BLAS builds differ too (a fresh machine got 10.48328126 against the reference's 10.48328174). 1e-6 is the
    # precision of a Fréchet distance through sqrtm, and still catches any real change of the formula.
    assert ftd == pytest.approx(EXPECTED["ftd"]["FGD_mu_inner_float64"], rel=1e-6)
    assert np.float32(ftd) == pytest.approx(EXPECTED["ftd"]["FGD_mu"], rel=1e-6)
    both = metrics.frechet_template_distance(np.concatenate([pm, pl], 1), np.concatenate([gm, gl], 1))
    assert both == pytest.approx(EXPECTED["ftd"]["FGD_mu_logvar"], rel=1e-6)
    f64 = metrics.frechet_template_distance(pm.astype(np.float64), gm.astype(np.float64))
    assert f64 == pytest.approx(EXPECTED["ftd"]["FGD_mu_all_float64_inputs"], rel=1e-6)


def test_ftd_of_a_set_with_itself_is_zero_and_grows_with_shift():
    """FTD is ~0 between identical sets and equals the squared mean shift for a translated copy."""
    feats = np.random.default_rng(0).normal(size=(200, 8))
    assert abs(metrics.frechet_template_distance(feats, feats)) < 1e-6
    assert metrics.frechet_template_distance(feats + 2.0, feats) == pytest.approx(8 * 4.0, rel=1e-6)


def test_singular_covariances_use_the_retry():
    """Rank-deficient embedding sets (fewer clips than dimensions) still give a finite distance."""
    rng = np.random.default_rng(1)
    assert np.isfinite(metrics.frechet_template_distance(rng.normal(size=(5, 32)), rng.normal(size=(6, 32))))


def test_bad_metric_inputs_are_named():
    """Shape mismatches and non-finite embeddings raise KeypointError."""
    with pytest.raises(KeypointError, match="one shape"):
        metrics.l2_distance(np.zeros((2, 121, 2)), np.zeros((3, 121, 2)))
    with pytest.raises(KeypointError, match="clips, frames"):
        metrics.lip_sync_error(np.zeros((64, 121, 2)), np.zeros((64, 121, 2)))
    with pytest.raises(KeypointError, match="non-finite"):
        metrics.frechet_template_distance(np.full((4, 3), np.nan), np.zeros((4, 3)))
    with pytest.raises(KeypointError, match="at least two"):
        metrics.frechet_template_distance(np.zeros((1, 3)), np.zeros((4, 3)))


def test_l1div_and_diversity_on_known_signals():
    """L1Div of a still clip is 0 and of a square wave ±a on every coordinate is 2a per point; the diversity of
    identical samples is 0 and of samples offset by (c, c) is 2c per point for every pair."""
    still = np.ones((3, 64, 121, 2))
    assert metrics.l1_div(still) == 0.0
    a = 5.0
    square = np.where((np.arange(64) // 8) % 2 == 0, a, -a)[None, :, None, None] * np.ones((2, 64, 121, 2))
    assert metrics.l1_div(square) == pytest.approx(2 * a)
    rng = np.random.default_rng(0)
    base = rng.normal(size=(4, 64, 121, 2))
    assert metrics.pairwise_diversity(np.stack([base, base, base])) == 0.0
    c = 3.0
    assert metrics.pairwise_diversity(np.stack([base, base + c])) == pytest.approx(2 * c)
    assert metrics.pairwise_diversity(np.stack([base, base + c, base + 2 * c])) == pytest.approx(2 * c * 4 / 3)
    with pytest.raises(KeypointError, match="samples >= 2"):
        metrics.pairwise_diversity(base[None])


def test_lip_energy_correlation_follows_the_audio():
    """An opening that follows the frame energy correlates fully, one that ignores it not at all."""
    rng = np.random.default_rng(1)
    frames = 60
    gains = np.repeat(np.where(np.arange(frames // 6) % 2 == 0, 0.3, 0.003), 6)  # loud and quiet stretches
    bounds = np.arange(frames + 1) * 16000 // 15  # frame f = samples [f·16000 // 15, (f+1)·16000 // 15)
    audio = np.concatenate([g * rng.standard_normal(b - a) for g, a, b in zip(gains, bounds[:-1], bounds[1:],
                                                                                strict=True)])
    db = 20 * np.log10(gains)
    assert metrics.lip_energy_correlation(db - db.min(), audio) > 0.99
    assert abs(metrics.lip_energy_correlation(rng.normal(size=frames), audio)) < 0.4
