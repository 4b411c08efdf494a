"""The generator's building blocks in numpy, float32, channels-last: ``(H, W, C)`` maps and ``(T, C)`` tracks.

Each function mirrors one torch call of ``sdt_core.models`` on a single sample (no batch axis): ``conv`` (the 2-D
and 1-D convolutions, no bias unless given) as im2col + a matrix product per block of output columns,
``instance_norm2d`` (a group norm with a group per channel), ``channel_norm1d`` (the reference's transposed
instance norm: every time step normalised across its channels), ``batch_norm`` in eval mode, ``leaky_relu`` and the
``align_corners=False`` linear resizes of ``F.interpolate``. Channels-last keeps each patch's values contiguous,
which is what both ways of multiplying (``products.py``) want.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import as_strided

from .products import Products

EPS = 1e-5  # torch's default for every norm here
BLOCK_BYTES = 8 << 20  # one block of im2col columns: bounds memory and stays near the cache


@dataclass(frozen=True)
class ConvWeight:
    """A convolution's weight laid out for channels-last im2col: ``(O, kh·kw·C)``, plus its geometry."""

    matrix: np.ndarray  # (O, kh * kw * C) float32, C fastest
    kh: int
    kw: int
    stride: int
    padding: tuple[int, int]  # rows (0 for a 1-D convolution), columns
    bias: np.ndarray | None = None  # (O,)

    @classmethod
    def from_torch(cls, weight: np.ndarray, stride: int, padding: int,
                   bias: np.ndarray | None = None) -> ConvWeight:
        """From torch's ``(O, C, kh, kw)`` (Conv2d) or ``(O, C, k)`` (Conv1d) layout."""
        if weight.ndim == 3:
            weight, pad = weight[:, :, None, :], (0, padding)
        else:
            pad = (padding, padding)
        out_ch, _, kh, kw = weight.shape
        matrix = np.ascontiguousarray(weight.transpose(0, 2, 3, 1), np.float32).reshape(out_ch, -1)
        return cls(matrix, kh, kw, stride, pad, bias)

    @property
    def out_channels(self) -> int:
        return self.matrix.shape[0]


def conv(x: np.ndarray, w: ConvWeight, products: Products) -> np.ndarray:
    """``(H, W, C)`` -> ``(Ho, Wo, O)`` with zero padding; a 1-D ``(T, C)`` track gives ``(To, O)``."""
    one_d = x.ndim == 2
    if one_d:
        x = x[None]
    ph, pw = w.padding
    xp = np.pad(x, ((ph, ph), (pw, pw), (0, 0))) if ph or pw else np.ascontiguousarray(x)
    hp, wp, c = xp.shape
    ho, wo = (hp - w.kh) // w.stride + 1, (wp - w.kw) // w.stride + 1
    sh, sw, sc = xp.strides
    patches = as_strided(xp, (ho, wo, w.kh, w.kw, c), (sh * w.stride, sw * w.stride, sh, sw, sc))
    k = w.kh * w.kw * c
    out = np.empty((ho, wo, w.out_channels), np.float32)
    step = max(1, min(BLOCK_BYTES // (4 * k * ho), -(-wo // products.threads)))
    blocks = [(lo, min(wo, lo + step)) for lo in range(0, wo, step)]

    def run(block: tuple[int, int]) -> None:
        lo, hi = block
        cols = patches[:, lo:hi].reshape(ho * (hi - lo), k)  # the copy im2col makes
        out[:, lo:hi] = products(cols, w.matrix).reshape(ho, hi - lo, -1)

    products.map(run, blocks)
    if w.bias is not None:
        out += w.bias
    return out[0] if one_d else out


def instance_norm2d(x: np.ndarray, eps: float = EPS) -> np.ndarray:
    """Each channel of ``(H, W, C)`` to zero mean, unit (biased) variance over H×W; in place.

    The sums run in float64: over 10^5 positions a float32 running sum would drift by more than the 1e-4 that
    the engine keeps to the torch model.
    """
    flat = x.reshape(-1, x.shape[-1])
    flat -= flat.mean(axis=0, dtype=np.float64).astype(np.float32)
    var = np.square(flat).mean(axis=0, dtype=np.float64)
    flat *= (1.0 / np.sqrt(var + eps)).astype(np.float32)
    return x


def channel_norm1d(x: np.ndarray, eps: float = EPS) -> np.ndarray:
    """Each time step of ``(T, C)`` to zero mean, unit (biased) variance across its C channels; in place."""
    x -= x.mean(axis=1, keepdims=True)
    var = np.square(x).mean(axis=1, keepdims=True)
    x *= 1.0 / np.sqrt(var + np.float32(eps))
    return x


def batch_norm(x: np.ndarray, weight: np.ndarray, bias: np.ndarray, mean: np.ndarray, var: np.ndarray,
               eps: float = EPS) -> np.ndarray:
    """Eval-mode batch norm of channels-last ``(..., C)`` with running statistics and affine terms; in place."""
    scale = weight / np.sqrt(var + np.float32(eps))
    x *= scale
    x += bias - mean * scale
    return x


def leaky_relu(x: np.ndarray, slope: float | None) -> np.ndarray:
    """LeakyReLU(slope) for 0 <= slope < 1, ReLU when ``slope`` is None; in place."""
    if slope is None:
        return np.maximum(x, 0.0, out=x)
    return np.maximum(x, np.float32(slope) * x, out=x)


def _source_index(out_len: int, in_len: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left and right source indices and the right weight of each output position (align_corners False).

    The positions are computed in float32 as torch does: ``max((i + 0.5) · in/out - 0.5, 0)``.
    """
    scale = np.float32(in_len / out_len)
    src = np.maximum((np.arange(out_len, dtype=np.float32) + np.float32(0.5)) * scale - np.float32(0.5),
                     np.float32(0.0))
    left = np.minimum(src.astype(np.int64), in_len - 1)
    right = np.minimum(left + 1, in_len - 1)
    return left, right, (src - left).astype(np.float32)


def resize_linear(x: np.ndarray, length: int, axis: int = 0) -> np.ndarray:
    """Linear resampling of ``x`` along ``axis`` to ``length`` (``F.interpolate(..., align_corners=False)``)."""
    in_len = x.shape[axis]
    if in_len == length:
        return x
    left, right, w = _source_index(length, in_len)
    shape = [1] * x.ndim
    shape[axis] = length
    w = w.reshape(shape)
    return np.take(x, left, axis=axis) * (np.float32(1.0) - w) + np.take(x, right, axis=axis) * w
