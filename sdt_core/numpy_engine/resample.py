"""Band-limited resampling in numpy: a Kaiser-windowed sinc, evaluated as a polyphase filter.

The torch path resamples with soxr (quality "HQ"); Blender's own resamplers are either slow (audaspace's
high-quality one runs at about a third of real time in Blender 3.4) or alias audibly (its linear one). This one
keeps the band the mel front-end reads (up to 7.5 kHz of the 8 kHz Nyquist) flat and the rest out, and gives the
same number of samples as soxr: ``round(n · dst / src)``, halves rounded up. docs/addon.md records how close it
comes to soxr and what that does to the keypoints.
"""

from __future__ import annotations

from math import gcd

import numpy as np
from numpy.lib.stride_tricks import as_strided

ZERO_CROSSINGS = 32  # sinc lobes on each side of the centre, at the lower of the two rates
ROLLOFF = 0.98  # the cutoff as a fraction of the lower Nyquist frequency: 7.84 kHz when the output is 16 kHz
KAISER_BETA = 7.0  # stop band about 70 dB down
BLOCK = 1 << 16  # output samples per product, to bound memory


def output_length(n: int, src: int, dst: int) -> int:
    """Samples after resampling ``n`` samples from ``src`` Hz to ``dst`` Hz, as soxr counts them."""
    return (2 * n * dst + src) // (2 * src)


def _phase_table(up: int, down: int) -> tuple[np.ndarray, int]:
    """Filter taps for each of the ``up`` output phases ``(up, 2·half)`` and the half length ``half``.

    Output sample ``n`` sits at input position ``n · down / up``; its taps weight the inputs from
    ``floor(position) - half + 1`` to ``floor(position) + half``.
    """
    cutoff = ROLLOFF * min(1.0, up / down)  # in units of the input Nyquist frequency
    width = ZERO_CROSSINGS / cutoff  # the window's half width, in input samples
    half = int(np.ceil(width))
    frac = (np.arange(up) * down % up) / up  # fractional part of each phase's position
    offsets = np.arange(-half + 1, half + 1)
    d = frac[:, None] - offsets[None, :]  # distance from each tap to the output position, input samples
    inside = np.clip(1.0 - (d / width) ** 2, 0.0, None)
    taps = cutoff * np.sinc(cutoff * d) * np.i0(KAISER_BETA * np.sqrt(inside)) / np.i0(KAISER_BETA)
    taps[np.abs(d) >= width] = 0.0
    return taps.astype(np.float32), half


def resample(x: np.ndarray, src: int, dst: int) -> np.ndarray:
    """A 1-D float32 signal at ``src`` Hz -> ``dst`` Hz (zeros assumed beyond both ends)."""
    if src <= 0 or dst <= 0:
        raise ValueError(f"sample rates must be positive, got {src} and {dst}")
    x = np.asarray(x, np.float32).reshape(-1)
    g = gcd(int(src), int(dst))
    up, down = int(dst) // g, int(src) // g
    if up == down:
        return x.copy()
    n_out = output_length(x.size, int(src), int(dst))
    taps, half = _phase_table(up, down)
    padded = np.concatenate([np.zeros(half, np.float32), x, np.zeros(half + down + 1, np.float32)])
    out = np.empty(n_out, np.float32)
    stride = padded.strides[0]
    for phase in range(min(up, n_out)):
        count = (n_out - phase + up - 1) // up  # outputs phase, phase + up, phase + 2·up, ...
        first = phase * down // up + 1  # padded index of the first tap of the first of them
        for lo in range(0, count, BLOCK):
            m = min(BLOCK, count - lo)
            start = first + lo * down
            rows = as_strided(padded[start:], (m, 2 * half), (stride * down, stride))
            out[phase + up * lo : phase + up * (lo + m) : up] = rows @ taps[phase]
    return out
