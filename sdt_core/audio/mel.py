"""The speech front-end: linear-power mel spectrogram, computed exactly as the reference's torchaudio module.

STFT n_fft 512 with a periodic Hann window of 400 centred in it, hop 160, ``center=True`` with reflect padding,
power 2; 80 HTK-mel triangles from 55 to 7500 Hz without area normalisation; no log, no normalisation.
A clip of N samples gives ``1 + N // 160`` mel frames.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ..models.config import AudioConfig


def _hz_to_mel(f: float) -> float:
    return 2595.0 * math.log10(1.0 + f / 700.0)


def mel_filterbank(cfg: AudioConfig) -> torch.Tensor:
    """HTK triangular filters, ``(n_fft // 2 + 1, n_mels)``, unnormalised (torchaudio ``norm=None``)."""
    n_freqs = cfg.n_fft // 2 + 1
    all_freqs = torch.linspace(0, cfg.sample_rate // 2, n_freqs, device="cpu")
    m_pts = torch.linspace(_hz_to_mel(cfg.f_min), _hz_to_mel(cfg.f_max), cfg.n_mels + 2, device="cpu")
    f_pts = 700.0 * (10 ** (m_pts / 2595.0) - 1.0)
    f_diff = f_pts[1:] - f_pts[:-1]  # (n_mels + 1,)
    slopes = f_pts[None, :] - all_freqs[:, None]  # (n_freqs, n_mels + 2)
    down = -slopes[:, :-2] / f_diff[:-1]
    up = slopes[:, 2:] / f_diff[1:]
    return torch.clamp(torch.minimum(down, up), min=0.0)


class MelSpectrogram(nn.Module):
    """Waveform ``(B, N)`` or ``(N,)`` at ``cfg.sample_rate`` -> mel ``(B, n_mels, 1 + N // hop)``."""

    def __init__(self, cfg: AudioConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or AudioConfig()
        # Built on the CPU even inside a ``meta`` device context (the weight checks build models there): these
        # buffers are small, computed from the config and never loaded, and meta kernels for them cost seconds.
        window = torch.hann_window(self.cfg.win_length, periodic=True, device="cpu")
        self.register_buffer("window", window, persistent=False)
        self.register_buffer("fb", mel_filterbank(self.cfg), persistent=False)

    def forward(self, wave: torch.Tensor) -> torch.Tensor:
        if wave.ndim == 1:
            wave = wave[None]
        if wave.shape[-1] <= self.cfg.n_fft // 2:
            raise ValueError(f"audio of {wave.shape[-1]} samples is too short for reflect padding of the STFT")
        spec = torch.stft(wave, self.cfg.n_fft, hop_length=self.cfg.hop_length, win_length=self.cfg.win_length,
                          window=self.window, center=True, pad_mode="reflect", normalized=False, onesided=True,
                          return_complex=True)  # (B, n_freqs, T_mel)
        power = spec.real.square() + spec.imag.square()
        return torch.matmul(power.transpose(1, 2), self.fb).transpose(1, 2)  # (B, n_mels, T_mel)
