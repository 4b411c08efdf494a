"""Per-frame speech prosody at the keypoint rate (15 fps) from 16 kHz mono audio, with numpy and scipy only.

Two time grids are used:

* **Keypoint frames** (15 fps): frame ``f`` covers samples ``[f·16000 // 15, (f+1)·16000 // 15)``; a signal of
  ``n`` samples has ``N = n·15 // 16000`` frames (the reference's count; trailing samples are ignored).
* **Analysis hops** (100 Hz): hop ``j`` is centred on sample ``160·j + 80``. Envelopes, pitch and syllable nuclei
  are computed on this grid; a keypoint frame averages the hops whose centres fall inside it (6 or 7 hops).

Features (see :class:`Prosody`):

* energy: RMS over exactly the frame's samples, in dB relative to the signal's 95th-percentile frame
  ("normalised per utterance"), and ``loudness = clip(1 + energy_db / 30, 0, 1)``;
* syllable envelope: the 250-2500 Hz band energy (dB, 25 ms windows) band-passed to the 2-8 Hz syllable-modulation
  range (zero-phase Butterworth); syllable nuclei are the peaks of the 8 Hz low-passed band envelope
  (>= 2 dB prominence, >= 120 ms apart, at most 20 dB below the reference, voiced); onset strength is the rise
  rate of that low-passed envelope (dB/s, half-wave rectified);
* pitch: YIN (de Cheveigné & Kawahara 2002) over 50-400 Hz on the 40-1000 Hz band-passed signal: 25 ms
  difference function for lags 40-320 samples, cumulative-mean normalisation, the first dip below 0.15
  followed to its local minimum (else the global minimum), parabolic refinement. Voicing probability is
  ``clip((0.5 - d')/0.4, 0, 1)`` of the dip depth ``d'``, zero below -40 dB; a hop is voiced when it is >= 0.5;
* pauses: runs of >= 3 frames (200 ms) whose energy is below -30 dB.

All of it is vectorised; one minute of audio takes about 0.25 s on 2 CPU cores.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from scipy import fft as sp_fft
from scipy import signal

from ..audio.rate import SAMPLE_RATE as MODEL_SAMPLE_RATE

SAMPLE_RATE: Final = MODEL_SAMPLE_RATE  # the benchmark speaker's speech is at the model's rate
FPS: Final = 15
HOP: Final = 160  # analysis hop in samples (100 Hz)
ENV_WINDOW: Final = 400  # 25 ms energy window of the analysis grid
YIN_WINDOW: Final = 400  # 25 ms YIN integration window
F0_MIN: Final = 50.0
F0_MAX: Final = 400.0
YIN_THRESHOLD: Final = 0.15
LOUDNESS_RANGE_DB: Final = 30.0
SILENCE_DB: Final = -30.0  # a frame this far below the reference is silent
VOICING_GATE_DB: Final = -40.0
MIN_PAUSE_FRAMES: Final = 3
_EPS: Final = 1e-10
_REF_FLOOR_DB: Final = -60.0  # the reference level never drops below this (all-silent input stays silent)


@dataclass(frozen=True)
class Prosody:
    """Speech features of one signal; every per-frame array has shape ``(N,)`` at :data:`FPS`.

    Attributes:
        energy_db: frame RMS energy, dB relative to the signal's 95th-percentile frame (speech peaks near 0).
        loudness: ``clip(1 + energy_db / 30, 0, 1)``: 0 in silence, 1 at the loud vowels.
        syllable: 2-8 Hz band-passed band-energy envelope, dB (zero mean, positive on syllable nuclei).
        onset: rise rate of the 8 Hz low-passed band envelope, dB/s, >= 0.
        voicing: mean voicing probability of the frame's hops, [0, 1].
        f0_hz: median F0 of the frame's voiced hops, Hz; 0 where fewer than half of its hops are voiced.
        pause: True inside pauses (>= 200 ms below -30 dB).
        nuclei_s: ``(K,)`` syllable-nucleus times, seconds from the start of the signal, increasing.
        nuclei_prominence: ``(K,)`` rank-normalised prominence in (0, 1] (1 = the most prominent nucleus):
            the rank of z(level) + z(peak prominence) + 0.7·z(pitch excursion in semitones).
        nuclei_pitch_st: ``(K,)`` F0 at the nucleus in semitones relative to the median voiced F0 (0 unvoiced).
        pitch_st: ``(N,)`` frame F0 in semitones relative to the median voiced F0, 0 where unvoiced.
        fps: frame rate of the per-frame arrays.
    """

    energy_db: np.ndarray
    loudness: np.ndarray
    syllable: np.ndarray
    onset: np.ndarray
    voicing: np.ndarray
    f0_hz: np.ndarray
    pause: np.ndarray
    nuclei_s: np.ndarray
    nuclei_prominence: np.ndarray
    nuclei_pitch_st: np.ndarray
    pitch_st: np.ndarray
    fps: int = FPS

    @property
    def num_frames(self) -> int:
        return int(self.energy_db.shape[0])


def num_frames(num_samples: int, fps: int = FPS, sample_rate: int = SAMPLE_RATE) -> int:
    """Keypoint frames in ``num_samples`` samples: ``floor(num_samples · fps / sample_rate)``."""
    return int(num_samples) * fps // sample_rate


def frame_bounds(num_samples: int, fps: int = FPS, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """Sample boundaries ``(N + 1,)`` int64: frame ``f`` covers ``[b[f], b[f+1])`` with ``b[f] = f·sr // fps``."""
    n = num_frames(num_samples, fps, sample_rate)
    return np.arange(n + 1, dtype=np.int64) * sample_rate // fps


def _sosfiltfilt(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Zero-phase filtering that also accepts signals shorter than scipy's default padding."""
    padlen = min(3 * (2 * len(sos) + 1), x.shape[-1] - 1)
    if padlen < 1:
        return x.copy()
    return signal.sosfiltfilt(sos, x, padlen=padlen)


def _window_power(x: np.ndarray, centres: np.ndarray, width: int) -> np.ndarray:
    """Mean square of ``x`` over ``[c - width/2, c + width/2)`` (clipped to the signal) for each centre."""
    cs = np.concatenate([[0.0], np.cumsum(x * x)])
    lo = np.clip(centres - width // 2, 0, len(x))
    hi = np.clip(centres + width // 2, 0, len(x))
    return (cs[hi] - cs[lo]) / np.maximum(hi - lo, 1)


def yin(audio: np.ndarray, sample_rate: int = SAMPLE_RATE, *, hop: int = HOP, fmin: float = F0_MIN,
        fmax: float = F0_MAX, threshold: float = YIN_THRESHOLD, chunk: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """YIN pitch on hops centred at ``hop·j + hop/2``: returns ``(f0_hz, dip)``, each ``(n // hop,)``.

    ``dip`` is the cumulative-mean-normalised difference ``d'`` at the chosen lag (0 = perfectly periodic, about 1
    for noise); ``f0_hz`` is ``sample_rate / lag`` with parabolic refinement (defined for every hop; use ``dip`` to
    decide voicing). ``audio`` should already be band-limited (see :func:`extract_prosody`).
    """
    x = np.asarray(audio, np.float64)
    n_hops = len(x) // hop
    tau_min = int(np.floor(sample_rate / fmax))
    tau_max = int(np.ceil(sample_rate / fmin))
    width = round(YIN_WINDOW * sample_rate / SAMPLE_RATE)
    seg_len = width + tau_max + 2
    if n_hops == 0:
        return np.zeros(0), np.ones(0)
    pad_left = seg_len // 2
    xp = np.concatenate([np.zeros(pad_left), x, np.zeros(seg_len)])
    # Hop j's segment starts at sample centre_j - pad_left of x, i.e. at index centre_j of xp (a strided view).
    frames = np.lib.stride_tricks.sliding_window_view(xp, seg_len)[hop // 2 :: hop][:n_hops]
    nfft = 1 << int(np.ceil(np.log2(seg_len + width)))
    taus = np.arange(tau_max + 2)
    f0 = np.empty(n_hops)
    dip = np.empty(n_hops)
    for s in range(0, n_hops, chunk):
        seg = frames[s : s + chunk]  # (B, seg_len)
        head = seg[:, :width]
        spec = sp_fft.rfft(seg, nfft, axis=1) * np.conj(sp_fft.rfft(head, nfft, axis=1))
        cross = sp_fft.irfft(spec, nfft, axis=1)[:, : tau_max + 2]
        cs = np.concatenate([np.zeros((len(seg), 1)), np.cumsum(seg * seg, axis=1)], axis=1)
        energy_tau = cs[:, taus + width] - cs[:, taus]  # sum of squares of seg[tau : tau + width]
        d = np.maximum(energy_tau[:, :1] + energy_tau - 2.0 * cross, 0.0)
        d[:, 0] = 0.0
        running = np.cumsum(d[:, 1:], axis=1)
        dprime = np.ones_like(d)
        dprime[:, 1:] = d[:, 1:] * taus[1:] / np.maximum(running, _EPS)
        dprime[:, 1:][running <= _EPS] = 1.0  # a silent window: no periodicity
        search = dprime[:, tau_min : tau_max + 1]
        below = search < threshold
        has_dip = below.any(axis=1)
        first = np.argmax(below, axis=1)
        rising = np.diff(search, axis=1, append=np.inf) > 0  # search[t + 1] > search[t]
        after = rising & (np.arange(search.shape[1])[None, :] >= first[:, None])
        local = np.argmax(after, axis=1)
        best = np.where(has_dip, local, np.argmin(search, axis=1)) + tau_min
        at_edge = (best <= tau_min) | (best >= tau_max)  # no dip inside the search range: not periodic
        rows = np.arange(len(seg))
        a, b, c = dprime[rows, best - 1], dprime[rows, best], dprime[rows, best + 1]
        denom = a - 2.0 * b + c
        shift = np.where(denom > _EPS, 0.5 * (a - c) / np.where(denom > _EPS, denom, 1.0), 0.0)
        shift = np.clip(shift, -1.0, 1.0)
        f0[s : s + chunk] = sample_rate / (best + shift)
        dip[s : s + chunk] = np.where(at_edge, np.maximum(b, 1.0), b)
    return f0, dip


def _runs_at_least(mask: np.ndarray, length: int) -> np.ndarray:
    """Keep only the True runs of ``mask`` that are at least ``length`` long."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    starts, ends = edges[0::2], edges[1::2]
    keep = (ends - starts) >= length
    out = np.zeros(len(mask) + 1, np.int64)
    np.add.at(out, starts[keep], 1)
    np.add.at(out, ends[keep], -1)
    return np.cumsum(out[:-1]) > 0


def _zscore(v: np.ndarray) -> np.ndarray:
    if v.size == 0:
        return v.astype(np.float64)
    sd = float(np.std(v))
    return (v - float(np.mean(v))) / sd if sd > 1e-9 else np.zeros_like(v)


def extract_prosody(audio: np.ndarray, sample_rate: int = SAMPLE_RATE, fps: int = FPS) -> Prosody:
    """Prosody of a 1-D 16 kHz mono signal (float, [-1, 1]); ``N = len(audio)·fps // 16000`` frames.

    Everything is normalised over the whole signal, so pass one utterance (or one level-matched recording).
    """
    if sample_rate != SAMPLE_RATE:
        raise ValueError(f"extract_prosody expects {SAMPLE_RATE} Hz audio, got {sample_rate} Hz")
    x = np.asarray(audio, np.float64)
    if x.ndim != 1:
        raise ValueError(f"extract_prosody expects a 1-D signal, got shape {x.shape}")
    x = x - (x.mean() if len(x) else 0.0)
    bounds = frame_bounds(len(x), fps, sample_rate)
    n = len(bounds) - 1

    # Frame energy over exactly the frame's samples.
    cs = np.concatenate([[0.0], np.cumsum(x * x)])
    frame_ms = (cs[bounds[1:]] - cs[bounds[:-1]]) / np.maximum(np.diff(bounds), 1)
    raw_db = 10.0 * np.log10(frame_ms + _EPS)
    ref_db = max(float(np.percentile(raw_db, 95)) if n else 0.0, _REF_FLOOR_DB)
    energy_db = raw_db - ref_db
    loudness = np.clip(1.0 + energy_db / LOUDNESS_RANGE_DB, 0.0, 1.0)

    # 100 Hz analysis grid and its mapping to keypoint frames.
    n_hops = len(x) // HOP
    centres = np.arange(n_hops) * HOP + HOP // 2
    hop_frame = centres * fps // sample_rate
    in_range = hop_frame < n
    hop_frame_c = np.minimum(hop_frame, max(n - 1, 0))
    counts = np.bincount(hop_frame_c[in_range], minlength=n).astype(np.float64)

    def per_frame(values: np.ndarray) -> np.ndarray:
        sums = np.bincount(hop_frame_c[in_range], weights=values[in_range], minlength=n)
        return sums / np.maximum(counts, 1.0)

    # Band envelope (vowel formant region), syllable modulation, onsets.
    band = _sosfiltfilt(signal.butter(2, [250.0, 2500.0], btype="bandpass", fs=sample_rate, output="sos"), x)
    band_db = 10.0 * np.log10(_window_power(band, centres, ENV_WINDOW) + _EPS) - ref_db
    band_db = np.maximum(band_db, -50.0)
    env_rate = sample_rate / HOP
    smooth_db = _sosfiltfilt(signal.butter(2, 8.0, fs=env_rate, output="sos"), band_db)
    syllable_hops = _sosfiltfilt(signal.butter(2, [2.0, 8.0], btype="bandpass", fs=env_rate, output="sos"), band_db)
    onset_hops = np.maximum(np.diff(smooth_db, prepend=smooth_db[:1]), 0.0) * env_rate

    # Pitch.
    # YIN at 8 kHz: the 40-1000 Hz band needs no more, and halving the rate quarters the FFT work.
    pitch_band = _sosfiltfilt(signal.butter(4, [40.0, 1000.0], btype="bandpass", fs=sample_rate, output="sos"), x)
    f0_hops, dip = yin(pitch_band[::2], sample_rate // 2, hop=HOP // 2)
    f0_hops, dip = f0_hops[:n_hops], dip[:n_hops]
    hop_db = 10.0 * np.log10(_window_power(x, centres, ENV_WINDOW) + _EPS) - ref_db
    voicing_hops = np.clip((0.5 - dip) / 0.4, 0.0, 1.0) * (hop_db > VOICING_GATE_DB)
    voiced = voicing_hops >= 0.5
    median_f0 = float(np.median(f0_hops[voiced])) if voiced.any() else 0.0

    voicing = per_frame(voicing_hops)
    voiced_frac = per_frame(voiced.astype(np.float64))
    f0_hz = np.zeros(n)
    if voiced.any() and n:
        # Median of the voiced hops of each frame: sort by (frame, f0) and pick the middle element per frame.
        vf, vv = hop_frame_c[voiced & in_range], f0_hops[voiced & in_range]
        order = np.lexsort((vv, vf))
        vf, vv = vf[order], vv[order]
        starts = np.searchsorted(vf, np.arange(n), side="left")
        ends = np.searchsorted(vf, np.arange(n), side="right")
        has = ends > starts
        lo_mid = (starts + ends - 1) // 2
        hi_mid = (starts + ends) // 2
        med = np.zeros(n)
        med[has] = 0.5 * (vv[lo_mid[has]] + vv[hi_mid[has]])
        f0_hz = np.where(voiced_frac >= 0.5, med, 0.0)
    pitch_st = np.where(f0_hz > 0, 12.0 * np.log2(np.maximum(f0_hz, 1.0) / max(median_f0, 1.0)), 0.0)

    pause = _runs_at_least(energy_db < SILENCE_DB, MIN_PAUSE_FRAMES)

    # Syllable nuclei and their prominence.
    if n_hops >= 3:
        peaks, props = signal.find_peaks(smooth_db, height=-20.0, distance=12, prominence=2.0)
        peaks_ok = voicing_hops[peaks] >= 0.2
        peaks, prom = peaks[peaks_ok], props["prominences"][peaks_ok]
    else:
        peaks, prom = np.zeros(0, np.int64), np.zeros(0)
    if voiced.any():
        nuc_st = np.where(voiced[peaks], 12.0 * np.log2(f0_hops[peaks] / max(median_f0, 1.0)), 0.0)
    else:
        nuc_st = np.zeros(len(peaks))
    score = _zscore(smooth_db[peaks]) + _zscore(prom) + 0.7 * _zscore(nuc_st)
    ranks = np.empty(len(peaks))
    ranks[np.argsort(score, kind="stable")] = np.arange(1, len(peaks) + 1)
    prominence = ranks / max(len(peaks), 1)

    return Prosody(
        energy_db=energy_db,
        loudness=loudness,
        syllable=per_frame(syllable_hops),
        onset=per_frame(onset_hops),
        voicing=voicing,
        f0_hz=f0_hz,
        pause=pause,
        nuclei_s=centres[peaks] / sample_rate,
        nuclei_prominence=prominence,
        nuclei_pitch_st=nuc_st,
        pitch_st=pitch_st,
        fps=fps,
    )
