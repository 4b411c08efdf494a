"""Zero-phase temporal smoothing with one strength control in [0, 1].

The whole take is known in advance, so the filter can look both ways: a symmetric kernel delays nothing, so it
adds no lag and no lag-induced drift (a causal One Euro filter would trail every gesture by its cut-off time).

* ``"gaussian"`` (default): Gaussian kernel, standard deviation ``smoothing × MAX_SIGMA_S`` seconds, signal edges
  reflected. Monotone step response (no overshoot, no ringing), static input stays exactly static, the mean over
  time is preserved. The −3 dB frequency is ``0.1325 / σ``: 2.65 Hz at smoothing 0.5, 1.33 Hz at 1.
* ``"savgol"``: Savitzky–Golay (scipy, imported only here), quadratic, window ``2·round(2.5 σ·fps) + 1`` frames
  (at least 5): keeps peaks sharper but overshoots steps by a few percent.

Both work on ``x − x[0]`` (so a constant track is filtered as exact zeros) and finish with a constant shift that
makes the output mean equal the input mean to rounding. The Gaussian path needs only numpy (Blender's Python has no
scipy).
"""

from __future__ import annotations

from typing import Final

import numpy as np

from ..errors import KeypointError

MAX_SIGMA_S: Final = 0.1  # seconds of Gaussian standard deviation at smoothing = 1
METHODS: Final = ("gaussian", "savgol")


def check_smoothing(smoothing: float) -> float:
    """``smoothing`` as a float in [0, 1], or :class:`KeypointError`."""
    try:
        s = float(smoothing)
    except (TypeError, ValueError) as exc:
        raise KeypointError(f"smoothing must be a number in [0, 1], got {smoothing!r}") from exc
    if not 0.0 <= s <= 1.0:
        raise KeypointError(f"smoothing must be in [0, 1] (0 = off), got {s}")
    return s


def sigma_frames(smoothing: float, fps: float) -> float:
    """Gaussian standard deviation in frames for a smoothing strength and frame rate."""
    return check_smoothing(smoothing) * MAX_SIGMA_S * float(fps)


def _reflect_index(n: int, radius: int) -> np.ndarray:
    """Indices of ``x`` padded by ``radius`` on both sides with half-sample reflection (d c b a | a b c d)."""
    idx = np.arange(-radius, n + radius)
    period = 2 * n
    idx = np.mod(idx, period)
    return np.where(idx >= n, period - 1 - idx, idx)


def _gaussian(x: np.ndarray, sigma: float) -> np.ndarray:
    radius = max(1, int(np.ceil(4.0 * sigma)))
    k = np.arange(-radius, radius + 1, dtype=np.float64)
    w = np.exp(-0.5 * (k / sigma) ** 2)
    w /= w.sum()
    n = x.shape[0]
    padded = x[_reflect_index(n, radius)]  # (n + 2r, ...)
    out = np.zeros_like(x)
    for i, wi in enumerate(w):
        out += wi * padded[i : i + n]
    return out


def _savgol(x: np.ndarray, sigma: float) -> np.ndarray:
    from scipy.signal import savgol_filter  # optional: not present in Blender's Python

    window = max(5, 2 * round(2.5 * sigma) + 1)
    if window > x.shape[0]:
        window = x.shape[0] if x.shape[0] % 2 else x.shape[0] - 1
    if window < 3:
        return x.copy()
    return savgol_filter(x, window, min(2, window - 1), axis=0, mode="interp")


def smooth_tracks(x: np.ndarray, fps: float, smoothing: float, *, method: str = "gaussian") -> np.ndarray:
    """Smooth every track of ``x`` along axis 0 (time).

    Args:
        x: ``(F, ...)`` values; angles must be unwrapped first (see :func:`smooth_angles`).
        fps: frames per second (the strength is defined in seconds, so it means the same at 15 or 30 fps).
        smoothing: 0 (off, returns a copy) to 1 (strongest).
        method: ``"gaussian"`` or ``"savgol"``.

    Returns:
        ``(F, ...)`` float64.
    """
    if method not in METHODS:
        raise KeypointError(f"smoothing method must be one of {METHODS}, got {method!r}")
    x = np.asarray(x, np.float64)
    sigma = sigma_frames(smoothing, fps)
    if sigma <= 0.0 or x.shape[0] < 2:
        return x.copy()
    base = x[:1]
    d = x - base  # a constant track becomes exact zeros, and stays exact zeros through a linear filter
    y = _gaussian(d, sigma) if method == "gaussian" else _savgol(d, sigma)
    y += d.mean(axis=0, keepdims=True) - y.mean(axis=0, keepdims=True)
    return y + base


def smooth_seconds(x: np.ndarray, fps: float, sigma_s: float) -> np.ndarray:
    """Gaussian zero-phase smoothing of ``(F, ...)`` with a standard deviation of ``sigma_s`` seconds (any size).

    The same filter as :func:`smooth_tracks` (constant tracks stay exact, the mean is kept), for callers whose
    kernel is not tied to the user's smoothing setting (the trunk angles, :mod:`.torso`).
    """
    x = np.asarray(x, np.float64)
    sigma = float(sigma_s) * float(fps)
    if sigma <= 0.0 or x.shape[0] < 2:
        return x.copy()
    d = x - x[:1]
    y = _gaussian(d, sigma)
    y += d.mean(axis=0, keepdims=True) - y.mean(axis=0, keepdims=True)
    return y + x[:1]


def smooth_angles(a: np.ndarray, fps: float, smoothing: float, *, method: str = "gaussian") -> np.ndarray:
    """:func:`smooth_tracks` for angles in radians ``(F, ...)``: unwrapped along time, smoothed, wrapped to (−π, π]."""
    a = np.unwrap(np.asarray(a, np.float64), axis=0)
    y = smooth_tracks(a, fps, smoothing, method=method)
    return np.angle(np.exp(1j * y))


__all__ = ["MAX_SIGMA_S", "METHODS", "check_smoothing", "sigma_frames", "smooth_angles", "smooth_seconds",
           "smooth_tracks"]
