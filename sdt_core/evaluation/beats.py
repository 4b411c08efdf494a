"""Beat consistency (BC) on 2-D keypoints: do the hands' kinematic beats fall on the speech's onsets?

No published 2-D keypoint version exists; this ports the EMAGE/BEAT2 definition (``shared/notes/
gesture_metrics.md`` §2a) to the SDT layout at 15 fps, with every parameter explicit (:class:`BeatConfig`):

1. **Audio onsets**: a spectral-flux onset detector after librosa's defaults, written with numpy: a 128-band mel
   power spectrogram (2048-sample Hann frames, hop 512, centred), in dB with an 80 dB floor below the peak; the
   onset strength is the mean over bands of the positive frame-to-frame increase; normalised to [0, 1], a frame is
   an onset where it is the maximum within ±30 ms, at least 0.07 above its mean over the 100 ms before and after,
   and at least 30 ms after the previous onset. (librosa floors these times to whole frames, which at 16 kHz
   leaves a maximum filter of one frame; here they are rounded, so ±1 frame.)
2. **Motion beats** per joint (both wrists, both elbows, both hand centroids): the 2-D speed by central
   differences, divided by the joint's mean speed over a reference set (the real clips by default); a beat is a
   local minimum of that speed over ``±order`` frames whose normalised speed exceeds ``threshold`` (a hand that
   has come to rest is not a beat).
3. **Score**: for every audio onset, ``exp(−d² / 2σ²)`` with ``d`` the distance in seconds to the joint's nearest
   motion beat (no beat: 0); the sum over onsets, joints and clips divided by their count. It is a recall of the
   audio by the motion: report it next to the real motion's own BC (ground truth on its own audio) and the real
   motion on mismatched audio (the floor).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from scipy import ndimage
from scipy.signal import argrelextrema

from ..errors import KeypointError
from ..keypoints import L_ELBOW, L_WRIST, LEFT_HAND_OFFSET, R_ELBOW, R_WRIST, RIGHT_HAND_OFFSET

SAMPLE_RATE: Final = 16000
N_FFT: Final = 2048
HOP: Final = 512
N_MELS: Final = 128
TOP_DB: Final = 80.0


@dataclass(frozen=True)
class BeatConfig:
    """Parameters of beat consistency.

    Attributes:
        order: a motion beat is the lowest speed within ±``order`` frames (3 at 15 fps ≈ EMAGE's 7 at 30 fps).
        threshold: and its speed, divided by the joint's mean speed, must exceed this (EMAGE: 0.3).
        sigma_s: width of the Gaussian score in seconds (0.3: EMAGE on BEAT; 0.1: HA2G/DiffGesture on TED).
        fps: keypoint frame rate.
        margin_s: onsets this close to either end of a clip are not scored (EMAGE: 2 s of long sequences; 0 for
            the 4.27 s evaluation clips).
    """

    order: int = 3
    threshold: float = 0.3
    sigma_s: float = 0.3
    fps: float = 15.0
    margin_s: float = 0.0


def _mel_filters(sr: int = SAMPLE_RATE, n_fft: int = N_FFT, n_mels: int = N_MELS) -> np.ndarray:
    """``(n_mels, n_fft // 2 + 1)`` triangular HTK-mel filters from 0 Hz to Nyquist, each normalised to unit area."""
    def hz_to_mel(f: np.ndarray | float) -> np.ndarray:
        return 2595.0 * np.log10(1.0 + np.asarray(f) / 700.0)

    def mel_to_hz(m: np.ndarray | float) -> np.ndarray:
        return 700.0 * (10.0 ** (np.asarray(m) / 2595.0) - 1.0)

    freqs = np.linspace(0.0, sr / 2.0, n_fft // 2 + 1)
    edges = mel_to_hz(np.linspace(hz_to_mel(0.0), hz_to_mel(sr / 2.0), n_mels + 2))
    lower, centre, upper = edges[:-2, None], edges[1:-1, None], edges[2:, None]
    tri = np.maximum(0.0, np.minimum((freqs - lower) / (centre - lower), (upper - freqs) / (upper - centre)))
    return tri * (2.0 / (upper - lower))


_FILTERS = _mel_filters()


def onset_strength(audio: np.ndarray) -> np.ndarray:
    """Spectral-flux onset strength per STFT frame ``(1 + len(audio) // 512,)``; frame ``j`` is at ``512 j / sr``."""
    x = np.asarray(audio, np.float64)
    if x.ndim != 1:
        raise KeypointError(f"onset detection needs mono audio, got shape {x.shape}")
    pad = N_FFT // 2
    x = np.pad(x, pad, mode="reflect" if len(x) > pad else "constant")
    frames = np.lib.stride_tricks.sliding_window_view(x, N_FFT)[::HOP]  # (J, n_fft)
    spec = np.abs(np.fft.rfft(frames * np.hanning(N_FFT + 1)[:-1], axis=-1)) ** 2
    mel = spec @ _FILTERS.T  # (J, n_mels)
    db = 10.0 * np.log10(np.maximum(mel, 1e-10))
    db = np.maximum(db, db.max() - TOP_DB)
    flux = np.maximum(0.0, np.diff(db, axis=0)).mean(axis=1)
    return np.concatenate([[0.0], flux])


def onset_times(audio: np.ndarray, *, delta: float = 0.07, sr: int = SAMPLE_RATE) -> np.ndarray:
    """Onset times in seconds (increasing), by peak picking :func:`onset_strength` (module docstring, step 1)."""
    env = onset_strength(audio)
    env = env - env.min()
    if env.max() <= 0:
        return np.zeros(0)
    env = env / env.max()
    frames_s = sr / HOP
    half_max = max(1, round(0.03 * frames_s))
    avg = max(1, round(0.10 * frames_s))
    wait = max(1, round(0.03 * frames_s))
    local_max = ndimage.maximum_filter1d(env, 2 * half_max + 1, mode="constant")
    mean = ndimage.uniform_filter1d(env, 2 * avg + 1, mode="nearest")
    candidates = np.flatnonzero((env == local_max) & (env >= mean + delta))
    picked: list[int] = []
    for j in candidates:
        if not picked or j - picked[-1] > wait:
            picked.append(int(j))
    return np.asarray(picked, np.float64) * HOP / sr


def beat_joints(points: np.ndarray) -> np.ndarray:
    """``(T, 121, 2)`` -> ``(T, 6, 2)``: right and left wrist, elbow and hand centroid."""
    points = np.asarray(points, np.float64)
    hands = [points[:, off : off + 21].mean(axis=1) for off in (RIGHT_HAND_OFFSET, LEFT_HAND_OFFSET)]
    return np.stack([points[:, R_WRIST], points[:, L_WRIST], points[:, R_ELBOW], points[:, L_ELBOW], *hands], axis=1)


def joint_speed(points: np.ndarray) -> np.ndarray:
    """Central-difference 2-D speed of the beat joints ``(T, 6)`` (one-sided at the ends)."""
    joints = beat_joints(points)
    return np.linalg.norm(np.gradient(joints, axis=0), axis=-1)


def mean_joint_speed(clips: Sequence[np.ndarray]) -> np.ndarray:
    """``(6,)`` mean speed of each beat joint over the clips (the normaliser of :func:`motion_beats`)."""
    return np.concatenate([joint_speed(c) for c in clips]).mean(axis=0)


def motion_beats(points: np.ndarray, norm_speed: np.ndarray, cfg: BeatConfig = BeatConfig()) -> list[np.ndarray]:
    """Motion-beat times (seconds, frame centres) of each beat joint of ``(T, 121, 2)`` points."""
    speed = joint_speed(points) / np.maximum(np.asarray(norm_speed, np.float64), 1e-9)
    out = []
    for j in range(speed.shape[1]):
        s = speed[:, j]
        minima = argrelextrema(s, np.less, order=cfg.order)[0]
        keep = minima[s[minima] > cfg.threshold]
        out.append((keep + 0.5) / cfg.fps)
    return out


@dataclass(frozen=True)
class BeatScore:
    """Summed Gaussian scores and the number of scored (onset, joint) pairs; ``value`` is their ratio."""

    total: float
    count: int

    @property
    def value(self) -> float:
        return self.total / self.count if self.count else float("nan")

    def __add__(self, other: BeatScore) -> BeatScore:
        return BeatScore(self.total + other.total, self.count + other.count)


def clip_beat_score(points: np.ndarray, onsets: np.ndarray, norm_speed: np.ndarray,
                    cfg: BeatConfig = BeatConfig()) -> BeatScore:
    """BC of one clip: its motion ``(T, 121, 2)`` against audio onset times (seconds from the clip start)."""
    duration = len(points) / cfg.fps
    onsets = np.asarray(onsets, np.float64)
    onsets = onsets[(onsets >= cfg.margin_s) & (onsets <= duration - cfg.margin_s)]
    total, count = 0.0, 0
    for beats in motion_beats(points, norm_speed, cfg):
        count += len(onsets)
        if len(beats) and len(onsets):
            d = np.abs(onsets[:, None] - beats[None, :]).min(axis=1)
            total += float(np.exp(-(d * d) / (2.0 * cfg.sigma_s**2)).sum())
    return BeatScore(total, count)


def beat_consistency(clips: Sequence[np.ndarray], onsets: Sequence[np.ndarray], norm_speed: np.ndarray,
                     cfg: BeatConfig = BeatConfig()) -> float:
    """BC over clips: ``clips[i] (T, 121, 2)`` scored against ``onsets[i]`` (seconds)."""
    if len(clips) != len(onsets):
        raise KeypointError(f"beat consistency needs one onset list per clip, got {len(clips)} and {len(onsets)}")
    score = BeatScore(0.0, 0)
    for c, o in zip(clips, onsets, strict=True):
        score = score + clip_beat_score(c, o, norm_speed, cfg)
    return score.value


def mismatched(items: Sequence, shift: int | None = None) -> list:
    """``items`` rolled by ``shift`` (default: half their number): every clip paired with another clip's audio."""
    n = len(items)
    k = n // 2 if shift is None else shift
    return [items[(i + k) % n] for i in range(n)]


__all__ = ["BeatConfig", "BeatScore", "beat_consistency", "beat_joints", "clip_beat_score", "joint_speed",
           "mean_joint_speed", "mismatched", "motion_beats", "onset_strength", "onset_times"]
