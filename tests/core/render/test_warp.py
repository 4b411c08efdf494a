"""The sampler and the limb transforms: exact on images and poses moved by known transforms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from sdt_core.render.pose_layout import LIMBS, NUM_JOINTS
from sdt_core.render.similarity import fit_similarity, limb_transforms
from sdt_core.render.warp import warp_affine

H, W = 40, 56  # not square, so a sampler that mixes up x and y cannot pass


def _ramp(coeffs: np.ndarray) -> torch.Tensor:
    """Channel c = a_c x + b_c y + d_c at pixel (x, y): bilinear sampling reproduces it exactly."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    img = np.stack([a * x + b * y + d for a, b, d in coeffs])
    return torch.from_numpy(img)[None].double()


def _similarity(angle: float, scale: float, tx: float, ty: float) -> np.ndarray:
    c, s = scale * math.cos(angle), scale * math.sin(angle)
    return np.array([[c, -s, tx], [s, c, ty]])


@pytest.mark.parametrize("matrix", [
    np.array([[1.0, 0.0, 3.0], [0.0, 1.0, -2.0]]),  # a shift
    _similarity(0.3, 0.9, 6.0, 4.0),  # rotation + scale + shift
    np.array([[0.8, 0.25, 2.5], [-0.1, 1.15, 1.0]]),  # a general affine map (shear, unequal scales)
])
def test_warp_is_exact_on_known_affine_maps(matrix):
    """Output pixel q shows input position A [q, 1]: exactly f(A q) for a linear image f, wherever A q is inside."""
    coeffs = np.array([[0.7, 0.2, 1.0], [-0.3, 1.1, 40.0], [0.05, -0.6, 30.0]])
    out = warp_affine(_ramp(coeffs), torch.from_numpy(matrix)[None])[0].numpy()
    y, x = np.mgrid[0:H, 0:W].astype(np.float64)
    sx = matrix[0, 0] * x + matrix[0, 1] * y + matrix[0, 2]
    sy = matrix[1, 0] * x + matrix[1, 1] * y + matrix[1, 2]
    inside = (sx >= 0) & (sx <= W - 1) & (sy >= 0) & (sy <= H - 1)
    assert inside.mean() > 0.5
    for c, (a, b, d) in enumerate(coeffs):
        np.testing.assert_allclose(out[c][inside], (a * sx + b * sy + d)[inside], atol=1e-9)
    assert np.all(out[:, (sx < -1) | (sx > W) | (sy < -1) | (sy > H)] == 0)  # outside: zeros


def test_a_dot_lands_where_the_transform_sends_it():
    """A single bright pixel at (x, y) = (10, 30) in the input shows at the output pixel A^-1 (10, 30)."""
    img = torch.zeros(1, 1, H, W, dtype=torch.float64)
    img[0, 0, 30, 10] = 1.0
    matrix = np.array([[1.0, 0.0, -7.0], [0.0, 1.0, 12.0]])  # output (x, y) shows input (x - 7, y + 12)
    out = warp_affine(img, torch.from_numpy(matrix)[None])[0, 0].numpy()
    assert np.unravel_index(out.argmax(), out.shape) == (30 - 12, 10 + 7) and out.max() == 1.0
    assert out.sum() == pytest.approx(1.0)


def test_least_squares_similarity_recovers_a_known_one():
    """From noiseless points, target -> source; one point gives a shift; no point the identity."""
    rng = np.random.default_rng(0)
    target = rng.uniform(0, 100, (3, 7, 2))
    truth = _similarity(-0.7, 1.3, 12.0, -5.0)
    source = target @ truth[:, :2].T + truth[:, 2]
    weight = np.ones((3, 7))
    weight[1, 1:] = 0  # one point only
    weight[2] = 0  # none
    fit = fit_similarity(torch.from_numpy(target), torch.from_numpy(source), torch.from_numpy(weight)).numpy()
    np.testing.assert_allclose(fit[0], truth, atol=1e-9)
    shift = source[1, 0] - target[1, 0]
    np.testing.assert_allclose(fit[1], [[1, 0, shift[0]], [0, 1, shift[1]]], atol=1e-9)
    np.testing.assert_allclose(fit[2], [[1, 0, 0], [0, 1, 0]])


def test_limb_transforms_of_a_moved_pose():
    """A whole pose moved by one similarity gives that similarity for every limb; an invalid limb is unusable."""
    rng = np.random.default_rng(1)
    target = rng.uniform(20, 200, (1, NUM_JOINTS, 2))
    truth = _similarity(0.2, 0.8, -9.0, 14.0)
    source = target @ truth[:, :2].T + truth[:, 2]
    valid = np.ones((1, NUM_JOINTS), bool)
    valid[0, list(LIMBS[7])] = False  # no left hand in the source
    transforms, usable = limb_transforms(torch.from_numpy(source), torch.from_numpy(valid),
                                         torch.from_numpy(target), torch.ones(1, NUM_JOINTS, dtype=torch.bool))
    assert transforms.shape == (1, 8, 2, 3) and usable[0].tolist() == [True] * 7 + [False]
    for limb in range(7):
        np.testing.assert_allclose(transforms[0, limb].numpy(), truth, atol=1e-4)
