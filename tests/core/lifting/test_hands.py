"""Finger curls from the 21 hand points: a projected hand model is recovered, real hands stay within limits."""

from __future__ import annotations

import numpy as np
import pytest

from sdt_core.keypoints import LEFT_HAND
from sdt_core.lifting.hands import THUMB_MAX_DEG, curl_limits, fit_hand, synthesize_hand
from sdt_core.lifting.rotations import rodrigues
from tests.core.lifting.test_take import TAKES, lifted, openpose_take

# Camera-from-hand rotation of a hand held up, fingers to the image top, palm toward the camera (camera axes:
# x right, y down, z away; hand axes: x to the thumb, y to the fingers, z out of the palm).
PALM_TO_CAMERA = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def _smooth(x: np.ndarray, frames: float) -> np.ndarray:
    """Gaussian smoothing along time with numpy (a smooth random motion for the model hand)."""
    k = np.arange(-int(4 * frames), int(4 * frames) + 1)
    w = np.exp(-0.5 * (k / frames) ** 2)
    w /= w.sum()
    pad = np.concatenate([x[:1].repeat(len(k) // 2, 0), x, x[-1:].repeat(len(k) // 2, 0)])
    return np.stack([np.tensordot(w, pad[i : i + len(k)], axes=1) for i in range(len(x))])


def _model_hands(n: int, seed: int, *, left: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(curls (n, 5, 3), camera-from-hand rotations (n, 3, 3))``: smooth curls and hand turns within ±50°."""
    rng = np.random.default_rng(seed)
    curl = np.zeros((n, 5, 3))
    curl[:, 1:, 0] = np.clip(_smooth(rng.uniform(0, 1.4, (n, 4)), 3) * 1.8 - 0.5, 0, np.deg2rad(85))
    curl[:, 1:, 1] = np.clip(_smooth(rng.uniform(0, 1.6, (n, 4)), 3) * 1.8 - 0.6, 0, np.deg2rad(95))
    curl[:, 1:, 2] = curl[:, 1:, 1] * 2 / 3
    thumb = np.clip(_smooth(rng.uniform(0, 1, (n, 1)), 3)[:, 0] * 2 - 0.5, 0, 1)
    curl[:, 0] = thumb[:, None] * np.deg2rad(np.asarray(THUMB_MAX_DEG))
    turn = _smooth(rng.normal(0, 1, (n, 3)), 8)
    rot = rodrigues(turn / np.abs(turn).max() * 0.87) @ PALM_TO_CAMERA
    if left:  # the left hand shows the back of the hand to the camera
        rot = rot @ np.diag([-1.0, 1.0, -1.0])
    return curl, rot


@pytest.mark.parametrize("left", [False, True])
def test_curls_of_a_projected_hand_model_are_recovered(left):
    """Curls of the hand model, turned ±50° and projected, come back within 1° on average and 6° in 99 % of joints."""
    curl, rot = _model_hands(120, 3 + left, left=left)
    fit = fit_hand(synthesize_hand(curl, rot, 40.0, np.array([-150.0, 250.0]), left=left), left=left,
                   shoulder_width=316.0)
    err = np.rad2deg(np.abs(fit.curl - curl))
    assert fit.valid.all() and err.mean() < 1.0 and np.percentile(err, 99) < 6.0
    truth_normal = rot[:, :, 2]  # palm normal in camera axes
    assert np.all(np.sign(fit.palm_normal[:, 2]) == np.sign(truth_normal[:, 2]))  # palm or back: never confused


def test_straight_and_fisted_hands_read_as_such():
    """The model hand held straight reads as 0° curl and as a fist reads as near-maximal curl, viewed from the side."""
    side_view = rodrigues(np.array([0.0, np.deg2rad(60.0), 0.0])) @ PALM_TO_CAMERA
    limits = curl_limits()
    fist = np.broadcast_to(limits * np.array([0.95, 0.9, 0.9])[None, :] * [[1, 1, 1]], (1, 5, 3)).copy()
    fist[:, 1:, 2] = fist[:, 1:, 1] * 2 / 3
    fist[:, 0] = 0.9 * limits[0]
    curls = np.concatenate([np.zeros((1, 5, 3)), fist])
    fit = fit_hand(synthesize_hand(curls, np.stack([side_view] * 2), 40.0, np.zeros(2), left=False), left=False,
                   shoulder_width=316.0)
    assert np.rad2deg(fit.curl[0]).max() < 1.0
    assert np.rad2deg(np.abs(fit.curl[1] - fist[0])).max() < 3.0


def test_undetected_hand_is_flagged_and_filled():
    """The signer's left hand, undetected in about half the frames (all points at one spot), is flagged as missing."""
    kp, conf, _fps = openpose_take()
    hand = kp[:, list(LEFT_HAND)]
    seen = conf[:, LEFT_HAND[0]] > 0
    fit = fit_hand(hand, left=True, shoulder_width=float(np.median(np.linalg.norm(kp[:, 4] - kp[:, 1], axis=-1))))
    assert np.array_equal(fit.valid, seen)
    assert np.all(np.isfinite(fit.curl)) and np.all(np.isnan(fit.error[~seen]))
    t = np.arange(len(seen))
    for joint in np.ndindex(5, 3):  # missing frames are interpolated between the frames that saw the hand
        track = fit.curl[(slice(None), *joint)]
        assert np.allclose(track[~seen], np.interp(t[~seen], t[seen], track[seen]))


@pytest.mark.parametrize("take", TAKES)
def test_finger_curls_stay_within_anatomical_limits(take):
    """On every real take, at strength 1 and 3, every joint's curl lies in [0, its limit] (90/100/80°, thumb less)."""
    limits = curl_limits()
    assert np.rad2deg(limits).max() == 100.0 and np.all(limits[0] < limits[1])
    for strength in (1.0, 3.0):
        curl = lifted(take, "a_pose", strength=strength).finger_curl
        assert np.all(curl >= 0.0) and np.all(curl <= limits + 1e-12)


def test_the_path_cost_smooths_curls_of_a_noisy_hand_and_a_bad_cost_is_refused():
    """Keypoint noise on the model hand: the shipped path cost gives curls with a smaller second difference than
    each frame's best cell on its own (cost 0); a negative or non-finite cost is a clear error."""
    curl, rot = _model_hands(90, 11, left=False)
    hand = synthesize_hand(curl, rot, 40.0, np.array([-150.0, 250.0]), left=False)
    hand = hand + np.random.default_rng(0).normal(0.0, 0.6, hand.shape)  # ~1.5 % of the palm length, in pixels
    free = fit_hand(hand, left=False, shoulder_width=316.0, curl_step_cost=0.0).curl
    path = fit_hand(hand, left=False, shoulder_width=316.0).curl
    assert np.abs(np.diff(path, 2, axis=0)).mean() < np.abs(np.diff(free, 2, axis=0)).mean()
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="curl_step_cost"):
            fit_hand(hand, left=False, shoulder_width=316.0, curl_step_cost=bad)
