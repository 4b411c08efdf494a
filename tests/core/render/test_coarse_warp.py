"""The coarse warp (no network, no weights) on a real frame of the fixture video and its real keypoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sdt_core.render.coarse_warp import coarse_warp, inpaint_background
from sdt_core.render.person_frames import load_person_frames
from sdt_core.render.pose_inputs import pose_inputs, to_bgr, to_tensor
from sdt_core.render.warp import warp_layers
from tests.core.render.conftest import PREPARED, VIDEO

SIZE = (256, 192)


@pytest.fixture(scope="module")
def person():
    return load_person_frames(PREPARED, SIZE, video=VIDEO)


def _render(person, source_points, target_points):
    src = torch.from_numpy(source_points[None]).float()
    tgt = torch.from_numpy(target_points[None]).float()
    valid = torch.from_numpy(person.valid[:1])
    inputs = pose_inputs(src, valid, tgt, valid, SIZE, person.scale)
    image = to_tensor(person.images[0])
    background = to_tensor(inpaint_background(person.images[0], inputs.hard[0, 1:].sum(0).numpy() > 0))
    return coarse_warp(image, inputs.hard, inputs.transforms, inputs.usable, background), inputs


def test_the_frames_are_on_the_canvas(person):
    """29 frames at 15 fps, 256 x 192, keypoints scaled with the frames (shoulders ~100 px apart)."""
    assert len(person) == 29 and person.images.shape == (29, *SIZE, 3)
    assert person.frame_numbers.tolist() == list(range(0, 58, 2))
    width = np.linalg.norm(person.points[:, 2] - person.points[:, 5], axis=-1)
    assert 80 < np.median(width) < 120 and person.scale == pytest.approx(np.median(width) / 331.085)


def test_coarse_warp_onto_its_own_keypoints_returns_the_source(person):
    """Every limb's transform is the identity, the layers cover their masks exactly: the source comes back."""
    out, inputs = _render(person, person.points[0], person.points[0])
    torch.testing.assert_close(inputs.transforms[0, inputs.usable[0]],
                               torch.tensor([[1.0, 0, 0], [0, 1.0, 0]]).expand(int(inputs.usable.sum()), 2, 3),
                               atol=1e-4, rtol=0)
    diff = np.abs(to_bgr(out[0]).astype(float) - person.images[0]) / 255
    assert diff.mean() < 0.005


def test_a_shifted_pose_moves_the_limbs_by_the_shift(person):
    """Target = source + (6, -4) px: inside each warped limb the output is the source moved by (6, -4)."""
    shift = np.array([6.0, -4.0])
    out, inputs = _render(person, person.points[0], person.points[0] + shift)
    alpha = warp_layers(inputs.hard[:, 1:, None], inputs.transforms)[0, :, 0].sum(0)  # (H, W) limb coverage
    inside = (alpha > 0.999).numpy()
    inside[:8] = inside[-8:] = False
    inside[:, :8] = inside[:, -8:] = False
    assert inside.mean() > 0.05
    moved = np.roll(person.images[0], (-4, 6), axis=(0, 1))  # output pixel (x, y) shows source (x - 6, y + 4)
    diff = np.abs(to_bgr(out[0]).astype(int) - moved.astype(int))[inside]
    assert diff.max() <= 1
