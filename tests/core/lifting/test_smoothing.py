"""Temporal smoothing: zero-phase, static stays static, steps settle, the mean and the timing are preserved."""

from __future__ import annotations

import numpy as np
import pytest

from sdt_core.errors import KeypointError
from sdt_core.keypoints import L_WRIST, R_SHOULDER
from sdt_core.lifting import lift_take, smooth_angles, smooth_tracks
from tests.core.lifting.test_take import a_pose_rig, demo_keypoints, lifted, synthetic_keypoints

METHODS = ("gaussian", "savgol")


@pytest.mark.parametrize("method", METHODS)
def test_a_static_pose_stays_exactly_static(method):
    """A real pose held still comes out bit-identical from the filter and identical in every lifted frame."""
    still = np.repeat(synthetic_keypoints()[:1], 20, axis=0)
    assert np.array_equal(smooth_tracks(still, 15.0, 1.0, method=method), still)
    out = lift_take(still, 15.0, a_pose_rig(), smoothing=1.0, smoothing_method=method)
    for name in ("shoulder", "elbow", "wrist", "elbow_pole", "head_rotation", "head_quaternion", "jaw",
                 "finger_curl", "eyelids", "brows"):
        track = getattr(out, name)
        assert np.array_equal(track, np.broadcast_to(track[:1], track.shape)), name
    assert np.abs(out.head_rotation).max() < 1e-12  # the held pose is the neutral pose


@pytest.mark.parametrize("method", METHODS)
def test_a_step_settles_to_the_step_value(method):
    """A step is reproduced exactly away from the edge; the Gaussian never overshoots, Savitzky–Golay by under 10 %."""
    step = np.concatenate([np.full(40, 2.0), np.full(40, 7.0)])
    out = smooth_tracks(step, 15.0, 1.0, method=method)
    assert np.abs(out[:30] - 2.0).max() < 1e-12 and np.abs(out[50:] - 7.0).max() < 1e-12
    if method == "gaussian":
        assert np.all(np.diff(out) >= -1e-12) and out.min() > 2.0 - 1e-12 and out.max() < 7.0 + 1e-12
    else:
        assert out.min() > 2.0 - 0.5 and out.max() < 7.0 + 0.5


@pytest.mark.parametrize("method", METHODS)
def test_the_mean_over_time_is_preserved(method):
    """Every keypoint track of the demo take keeps its mean over time to 1e-9 px through the filter."""
    kp = demo_keypoints()
    out = smooth_tracks(kp, 15.0, 1.0, method=method)
    assert np.abs(out.mean(axis=0) - kp.mean(axis=0)).max() < 1e-9
    assert np.abs(out - kp).max() > 1.0  # it did smooth


def test_smoothing_adds_no_lag_and_no_shoulder_drift():
    """Smoothing keeps a real wrist track's timing (cross-correlation peak at lag 0) and the shoulders' average."""
    kp = demo_keypoints()
    x = kp[:, L_WRIST, 1] - kp[:, L_WRIST, 1].mean()
    y = smooth_tracks(kp, 15.0, 1.0)[:, L_WRIST, 1] - kp[:, L_WRIST, 1].mean()
    lags = np.arange(-5, 6)
    corr = [np.dot(x[max(0, -k) : len(x) - max(0, k)], y[max(0, k) : len(y) - max(0, -k)]) for k in lags]
    assert lags[int(np.argmax(corr))] == 0
    rig = a_pose_rig()
    syn = synthetic_keypoints()
    for smoothing in (0.0, 1.0):
        out = lifted("synthetic", "a_pose", smoothing=smoothing)
        assert out.shoulder.mean(axis=0) == pytest.approx(rig.shoulders, abs=1e-12)
        raw_sw = np.median(np.linalg.norm(syn[:, 4] - syn[:, R_SHOULDER], axis=-1))
        assert out.info["shoulder_width_px"] == raw_sw  # the scale comes from the unsmoothed take


def test_smoothing_strength_is_defined_in_seconds():
    """The same smoothing setting smooths a motion equally at 15 and 30 fps (the kernel is set in seconds)."""
    t15, t30 = np.arange(60) / 15.0, np.arange(120) / 30.0
    sig15, sig30 = np.sin(2 * np.pi * 3.0 * t15), np.sin(2 * np.pi * 3.0 * t30)
    gain15 = np.ptp(smooth_tracks(sig15, 15.0, 1.0)[15:45]) / np.ptp(sig15[15:45])
    gain30 = np.ptp(smooth_tracks(sig30, 30.0, 1.0)[30:90]) / np.ptp(sig30[30:90])
    assert gain15 == pytest.approx(gain30, abs=0.05) and gain15 < 0.5


def test_angles_are_unwrapped_before_smoothing():
    """A head-like angle track that crosses ±180° is smoothed along its path, not averaged through 0."""
    a = np.deg2rad(np.linspace(170.0, 190.0, 30))
    wrapped = np.angle(np.exp(1j * a))
    out = smooth_angles(wrapped, 15.0, 1.0)
    assert np.abs(np.angle(np.exp(1j * (out - a)))).max() < np.deg2rad(1.0)


def test_smoothing_settings_are_checked():
    """A smoothing strength outside [0, 1] or an unknown method raises KeypointError."""
    with pytest.raises(KeypointError, match=r"smoothing must be in \[0, 1\]"):
        smooth_tracks(np.zeros(5), 15.0, -0.1)
    with pytest.raises(KeypointError, match="smoothing method must be one of"):
        smooth_tracks(np.zeros(5), 15.0, 0.5, method="one-euro")
