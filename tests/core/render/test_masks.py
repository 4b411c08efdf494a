"""Heatmaps peak at the keypoints; the limb priors are oriented Gaussians; the masks partition the image."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sdt_core.render.heatmaps import joint_heatmaps
from sdt_core.render.limb_masks import hard_masks, limb_priors, log_prior, with_background
from sdt_core.render.pose_layout import JOINT_GROUPS, LIMBS, from_openpose137, person_scale
from tests.core.render.conftest import PREPARED

SIZE = (720, 540)  # the fixture video's frames (H, W): the prepared keypoints are in its pixels


@pytest.fixture(scope="module")
def pose():
    """Frame 10 of the fixture video's real keypoints (hand raised; no left hand), 122 layout."""
    with np.load(PREPARED) as z:
        points, valid = from_openpose137(z["pose"])
    return torch.from_numpy(points[10:11]).float(), torch.from_numpy(valid[10:11]), person_scale(points, valid)


def test_heatmaps_peak_at_the_keypoints(pose):
    """Each body channel's maximum is the keypoint's pixel; every face and hand point sits on a peak of 1;
    a group with no valid point (the left hand) is all zero."""
    points, valid, scale = pose
    maps = joint_heatmaps(points, valid, SIZE, scale)[0]
    assert maps.shape == (13, *SIZE) and maps.min() >= 0 and maps.max() <= 1
    for ch in range(7):
        (j,) = JOINT_GROUPS[ch]
        if valid[0, j]:
            peak = np.unravel_index(int(maps[ch].argmax()), SIZE)
            assert np.abs(np.array(peak[::-1]) - points[0, j].numpy()).max() <= 0.5
    for ch in range(7, 12):
        for j in JOINT_GROUPS[ch]:
            x, y = np.rint(points[0, j].numpy()).astype(int)
            assert maps[ch, y, x] > 0.85
    assert not valid[0, list(JOINT_GROUPS[12])].any() and maps[12].max() == 0


def test_limb_priors_are_oriented_gaussians(pose):
    """Peak 1 at the centre of a limb's points, long along the limb; a limb with an invalid point has none."""
    points, valid, scale = pose
    priors = limb_priors(points, valid, SIZE, scale)[0]
    assert priors.shape == (8, *SIZE)
    a, b = LIMBS[2]  # right upper arm: shoulder -> elbow
    centre = (points[0, a] + points[0, b]) / 2
    axis = (points[0, b] - points[0, a]) / (points[0, b] - points[0, a]).norm()
    normal = torch.stack([-axis[1], axis[0]])

    def at(p):
        x, y = np.rint(p.numpy()).astype(int)
        return float(priors[2, y, x])

    assert at(centre) == pytest.approx(1.0, abs=0.01)
    assert at(centre + 40 * axis) > at(centre + 40 * normal)  # longer along the arm than across
    assert priors[7].max() == 0  # the left hand is not in view


def test_masks_partition_the_image(pose):
    """Hard masks: one-hot over background + 8 limbs at every pixel; the log prior is the log of the stack."""
    points, valid, scale = pose
    priors = limb_priors(points, valid, SIZE, scale, spread=1.5)
    hard = hard_masks(priors)
    assert hard.shape == (1, 9, *SIZE)
    assert torch.all(hard.sum(dim=1) == 1) and torch.all((hard == 0) | (hard == 1))
    assert hard[0, 1:].sum() > 0.03 * SIZE[0] * SIZE[1]  # the limbs take part of the picture, not nothing
    stacked = with_background(priors)
    assert torch.all(hard.argmax(1) == stacked.argmax(1))
    torch.testing.assert_close(log_prior(priors).exp(), stacked + 1e-10)
