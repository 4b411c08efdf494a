"""The speech front-end in numpy: the same linear-power mel spectrogram as ``sdt_core.audio.mel``.

STFT n_fft 512 with a periodic Hann window of 400 centred in it, hop 160, reflect padding of n_fft/2 on both
sides, power 2; 80 HTK-mel triangles from 55 to 7500 Hz without area normalisation; no log. The transform runs in
float64 (numpy's FFT), so it is at least as exact as torch's float32 one; the result is float32.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import as_strided

from ..models.config import AudioConfig


def _hz_to_mel(f: np.ndarray | float) -> np.ndarray:
    return 2595.0 * np.log10(1.0 + np.asarray(f, np.float64) / 700.0)


def mel_filterbank(cfg: AudioConfig) -> np.ndarray:
    """HTK triangular filters ``(n_fft // 2 + 1, n_mels)``, unnormalised (torchaudio ``norm=None``), float64."""
    n_freqs = cfg.n_fft // 2 + 1
    all_freqs = np.linspace(0.0, cfg.sample_rate // 2, n_freqs)
    m_pts = np.linspace(_hz_to_mel(cfg.f_min), _hz_to_mel(cfg.f_max), cfg.n_mels + 2)
    f_pts = 700.0 * (10.0 ** (m_pts / 2595.0) - 1.0)
    f_diff = f_pts[1:] - f_pts[:-1]  # (n_mels + 1,)
    slopes = f_pts[None, :] - all_freqs[:, None]  # (n_freqs, n_mels + 2)
    down = -slopes[:, :-2] / f_diff[:-1]
    up = slopes[:, 2:] / f_diff[1:]
    return np.maximum(np.minimum(down, up), 0.0)


class MelSpectrogram:
    """Waveform ``(N,)`` at ``cfg.sample_rate`` -> mel ``(n_mels, 1 + N // hop)`` float32."""

    def __init__(self, cfg: AudioConfig | None = None) -> None:
        self.cfg = cfg or AudioConfig()
        n = np.arange(self.cfg.win_length)
        hann = 0.5 - 0.5 * np.cos(2.0 * np.pi * n / self.cfg.win_length)  # periodic
        left = (self.cfg.n_fft - self.cfg.win_length) // 2
        self.window = np.zeros(self.cfg.n_fft)
        self.window[left : left + self.cfg.win_length] = hann
        self.fb = mel_filterbank(self.cfg)
        nonzero = [np.flatnonzero(self.fb[:, m]) for m in range(self.cfg.n_mels)]
        self._bands = [(int(b[0]), int(b[-1]) + 1) if b.size else (0, 0) for b in nonzero]  # each triangle's bins

    def __call__(self, wave: np.ndarray) -> np.ndarray:
        wave = np.asarray(wave, np.float64).reshape(-1)
        n_fft, hop = self.cfg.n_fft, self.cfg.hop_length
        if wave.size <= n_fft // 2:
            raise ValueError(f"audio of {wave.size} samples is too short for reflect padding of the STFT")
        padded = np.pad(wave, n_fft // 2, mode="reflect")
        frames = 1 + (padded.size - n_fft) // hop
        view = as_strided(padded, (frames, n_fft), (padded.strides[0] * hop, padded.strides[0]))
        spec = np.fft.rfft(view * self.window, axis=1)  # (T_mel, n_freqs)
        power = spec.real ** 2 + spec.imag ** 2
        mel = np.zeros((self.cfg.n_mels, frames))
        for m, (lo, hi) in enumerate(self._bands):  # each triangle spans a few bins: a banded product
            if hi > lo:
                mel[m] = power[:, lo:hi] @ self.fb[lo:hi, m]
        return mel.astype(np.float32)  # (n_mels, T_mel)
