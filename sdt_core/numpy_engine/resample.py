"""Band-limited resampling in numpy: a Kaiser-windowed sinc, evaluated as a polyphase filter with matrix products.

The torch path resamples with soxr (quality "HQ"); Blender's own resamplers are either slow (audaspace's
high-quality one runs at about a third of real time in Blender 3.4) or alias audibly (its linear one). This one
keeps the band the mel front-end reads (up to 7.5 kHz of the 8 kHz Nyquist) flat and the rest out, and gives the
same number of samples as soxr: ``round(n · dst / src)``, halves rounded up. With few phases (48 kHz: one) each
phase is one product over its strided input windows; with many (44.1 kHz: 160) every block of ``up`` outputs is one
row of a product with the bank of all phases, which wastes multiplications on zeros but makes a few large products
instead of hundreds of small ones. docs/numpy_engine.md records how close it comes to soxr and what that does to the
keypoints (``experiments/aud_resampling.py``).
"""

from __future__ import annotations

from math import gcd

import numpy as np
from numpy.lib.stride_tricks import as_strided

from .products import default_products

ZERO_CROSSINGS = 32  # sinc lobes on each side of the centre, at the lower of the two rates
ROLLOFF = 0.98  # the cutoff as a fraction of the lower Nyquist frequency: 7.84 kHz when the output is 16 kHz
KAISER_BETA = 7.0  # stop band about 70 dB down
BLOCK = 1 << 16  # output samples per matrix product, to bound memory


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


def _block_filter(up: int, down: int) -> tuple[np.ndarray, int]:
    """The taps of all ``up`` phases laid out on one window of input: ``(up, down + 2·half - 1)``, and ``half``.

    Outputs ``m·up + p`` (p = 0..up-1) read the inputs ``m·down - half + 1`` onwards, phase p from column
    ``floor(p · down / up)``, so one matrix product per block of ``m`` computes them all.
    """
    taps, half = _phase_table(up, down)
    bank = np.zeros((up, down + 2 * half - 1), np.float32)
    for phase, start in enumerate(np.arange(up) * down // up):
        bank[phase, start : start + 2 * half] = taps[phase]
    return bank, half


def _by_phase(padded: np.ndarray, up: int, down: int, n_out: int) -> np.ndarray:
    """Few phases (``up`` <= 4: 48, 32, 24, 8 kHz): one product per phase over its own strided windows.

    ``padded`` starts ``half`` zeros before the signal.
    """
    taps, half = _phase_table(up, down)
    out = np.empty(n_out, np.float32)
    stride = padded.strides[0]
    for phase in range(min(up, n_out)):
        count = (n_out - phase + up - 1) // up  # outputs phase, phase + up, phase + 2·up, ...
        first = phase * down // up + 1  # padded index of the first tap of the first of them
        for lo in range(0, count, BLOCK):
            m = min(BLOCK, count - lo)
            rows = as_strided(padded[first + lo * down :], (m, 2 * half), (stride * down, stride))
            out[phase + up * lo : phase + up * (lo + m) : up] = rows @ taps[phase]
    return out


def _by_block(padded: np.ndarray, up: int, down: int, n_out: int) -> np.ndarray:
    """Many phases (44.1, 22.05, 11.025 kHz): one product per block of windows against the bank of all phases.

    ``padded`` starts ``half`` zeros before the signal.
    """
    bank, _ = _block_filter(up, down)
    width, blocks = bank.shape[1], -(-n_out // up)
    stride = padded.strides[0]
    products = default_products()
    out = np.empty((blocks, up), np.float32)
    step = max(1, BLOCK // up)
    for lo in range(0, blocks, step):
        m = min(step, blocks - lo)
        rows = as_strided(padded[1 + lo * down :], (m, width), (stride * down, stride))  # overlapping windows
        out[lo : lo + m] = products(np.ascontiguousarray(rows), bank)
    return out.reshape(-1)[:n_out]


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
    half = _phase_table(up, down)[1]
    padded = np.concatenate([np.zeros(half, np.float32), x, np.zeros(half + 2 * down + 1, np.float32)])
    return (_by_phase if up <= 4 else _by_block)(padded, up, down, n_out)
