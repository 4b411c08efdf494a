"""Building blocks shared by the generator and the pose VAE: convolution -> normalisation -> activation."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import torch
import torch.nn.functional as F
from torch import nn

Norm = Literal["in", "bn", "none"]


class ChannelNorm1d(nn.Module):
    """The reference's "transposed" instance norm for 1-D features.

    Each time step's C-dim feature vector is normalised to zero mean and unit variance across channels
    (no affine, no running statistics, eps 1e-5): a LayerNorm over channels, applied to ``(B, C, T)``.
    """

    def __init__(self, eps: float = 1e-5) -> None:
        super().__init__()
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # (B, C, T) -> (B, T, C) -> normalise over C -> (B, C, T)
        return F.layer_norm(x.transpose(1, 2), (x.shape[1],), eps=self.eps).transpose(1, 2)


class InstanceNorm2d(nn.Module):
    """Instance norm without affine or running stats (eps 1e-5), as ``nn.InstanceNorm2d(affine=False)``.

    Computed as a group norm with one group per channel, which is the same operation and runs 3-4x faster on
    the CPU for the audio encoder's large feature maps (measured with torch 2.13 on 2 cores).
    """

    def __init__(self, eps: float = 1e-5) -> None:
        super().__init__()
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.group_norm(x, x.shape[1], eps=self.eps)


def _norm(kind: Norm, channels: int, dims: int) -> nn.Module:
    if kind == "none":
        return nn.Identity()
    if kind == "bn":
        return nn.BatchNorm1d(channels) if dims == 1 else nn.BatchNorm2d(channels)
    if kind == "in":
        return ChannelNorm1d() if dims == 1 else InstanceNorm2d()
    raise ValueError(f"unknown norm {kind!r}; expected 'in', 'bn' or 'none'")


class ConvNormAct(nn.Module):
    """Conv (no bias) -> norm -> LeakyReLU(slope) or ReLU.

    ``downsample=True`` uses kernel 4, stride 2, padding 1 (halves the length); otherwise kernel 3, stride 1,
    padding 1, unless an explicit kernel/stride/padding is given.
    """

    def __init__(self, in_ch: int, out_ch: int, *, dims: Literal[1, 2] = 1, downsample: bool = False,
                 kernel: int | tuple[int, int] | None = None, stride: int | None = None, padding: int | None = None,
                 norm: Norm = "in", leaky_slope: float | None = 0.2) -> None:
        super().__init__()
        kernel = kernel if kernel is not None else (4 if downsample else 3)
        stride = stride if stride is not None else (2 if downsample else 1)
        padding = padding if padding is not None else 1
        conv_cls: Callable[..., nn.Module] = nn.Conv1d if dims == 1 else nn.Conv2d  # a pair kernel: dims=2
        self.conv = conv_cls(in_ch, out_ch, kernel, stride, padding, bias=False)
        self.norm = _norm(norm, out_ch, dims)
        self.act = nn.LeakyReLU(leaky_slope, inplace=True) if leaky_slope is not None else nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.norm(self.conv(x)))


class Head1d(nn.Module):
    """Four 3-tap ConvNormAct blocks, then a 1x1 convolution with bias to the output channels."""

    def __init__(self, channels: int, out_ch: int, *, depth: int = 4, norm: Norm = "in",
                 leaky_slope: float | None = 0.2) -> None:
        super().__init__()
        self.layers = nn.Sequential(*(ConvNormAct(channels, channels, norm=norm, leaky_slope=leaky_slope)
                                      for _ in range(depth)))
        self.out = nn.Conv1d(channels, out_ch, kernel_size=1, bias=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out(self.layers(x))


def upsample_to(x: torch.Tensor, length: int) -> torch.Tensor:
    """Linear resampling of ``(B, C, T)`` to ``(B, C, length)`` (align_corners False)."""
    return F.interpolate(x, size=length, mode="linear", align_corners=False)


def standardise_over_time(x: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    """Each channel of ``(B, C, T)`` to zero mean and unit variance over time (cepstral mean/variance
    normalisation for MFCCs): the recurrent baselines' audio input, independent of the recording level."""
    mean = x.mean(dim=-1, keepdim=True)
    var = x.var(dim=-1, unbiased=False, keepdim=True)
    return (x - mean) / torch.sqrt(var + eps)
