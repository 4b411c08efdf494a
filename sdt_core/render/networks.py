"""The image-warp renderer's networks: the residual U-Net, the generator (stages A, C, D) and the discriminator.

Layout after Pose2Img (``shared/notes/sdt_reference.md`` §5), with the widths as parameters so that a per-person
renderer trains on two CPU cores and ships small: the reference's U-Nets have ``ngf=64`` (64 ... 512 channels) at
640 px; ours default to ``ngf=8`` capped at 64 channels with one residual block per level (the reference has
two), and a discriminator of the same block layout at ``ndf=8``: about 6 GFLOP per generator pass forward and
back at 256 x 192. One more change, for small batches on a CPU: instance normalisation (affine) instead of batch
normalisation, whose running statistics a batch of one or two does not estimate.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn.utils import spectral_norm

from .pose_layout import NUM_GROUPS, NUM_LIMBS
from .warp import warp_layers


@dataclass(frozen=True)
class NetworkConfig:
    """Widths of the renderer's networks. ``levels`` halvings: the image size must divide by ``2**levels``."""

    ngf: int = 8
    max_channels: int = 64
    levels: int = 5
    blocks: int = 1  # residual blocks per level (the reference has 2)
    ndf: int = 8

    def channels(self) -> list[int]:
        return [min(self.ngf * 2**i, self.max_channels) for i in range(self.levels)]

    def to_dict(self) -> dict[str, int]:
        return asdict(self)


def _norm(channels: int) -> nn.Module:
    return nn.InstanceNorm2d(channels, affine=True)


class ResBlock(nn.Module):
    """conv3 -> norm -> ReLU -> conv3 -> norm, plus the input, then ReLU."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Conv2d(channels, channels, 3, padding=1), _norm(channels), nn.ReLU(True),
                                  nn.Conv2d(channels, channels, 3, padding=1), _norm(channels))
        self.act = nn.ReLU(True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(x + self.body(x))


def _down(c_in: int, c_out: int, blocks: int, *, outermost: bool) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1)]
    if not outermost:
        layers.append(_norm(c_out))
    layers += [nn.ReLU(True), *(ResBlock(c_out) for _ in range(blocks))]
    return nn.Sequential(*layers)


def _up(c_in: int, c_out: int, blocks: int, *, outermost: bool) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Upsample(scale_factor=2, mode="nearest"), nn.Conv2d(c_in, c_out, 3, padding=1)]
    if not outermost:
        layers += [_norm(c_out), nn.ReLU(True), *(ResBlock(c_out) for _ in range(blocks))]
    return nn.Sequential(*layers)


class ResUNet(nn.Module):
    """U-Net with residual blocks: ``(B, c_in, H, W)`` -> ``(B, c_out, H, W)`` raw outputs (no activation).

    Each level down: conv3 stride 2, norm (not at the outermost), ReLU, ``config.blocks`` residual blocks (the
    reference has 2). Each level up: nearest x2, conv3, norm, ReLU, the residual blocks, except the outermost
    (upsample + conv3 only). Skips concatenate; the innermost level has none.
    """

    def __init__(self, c_in: int, c_out: int, config: NetworkConfig) -> None:
        super().__init__()
        ch = config.channels()
        self.downs = nn.ModuleList(_down(c_in if i == 0 else ch[i - 1], ch[i], config.blocks, outermost=i == 0)
                                   for i in range(len(ch)))
        ups = []
        for i in range(len(ch)):
            c_up_in = ch[i] if i == len(ch) - 1 else 2 * ch[i]  # the level below's output + this level's skip
            ups.append(_up(c_up_in, c_out if i == 0 else ch[i - 1], config.blocks, outermost=i == 0))
        self.ups = nn.ModuleList(ups)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for down in self.downs:
            x = down(x)
            skips.append(x)
        x = self.ups[-1](skips[-1])
        for i in range(len(self.ups) - 2, -1, -1):
            x = self.ups[i](torch.cat([x, skips[i]], dim=1))
        return x


@dataclass
class GeneratorOutput:
    """Every intermediate of one generator pass (``B`` images of ``H x W``)."""

    image: torch.Tensor  # (B, 3, H, W) in [-1, 1]
    segmentation: torch.Tensor  # (B, 9, H, W) soft source masks, background first; sums to 1 per pixel
    warped: torch.Tensor  # (B, 8, 3, H, W) warped limb layers
    foreground: torch.Tensor  # (B, 3, H, W)
    mask: torch.Tensor  # (B, 1, H, W) foreground weight
    background: torch.Tensor  # (B, 3, H, W)


class WarpGenerator(nn.Module):
    """Source image + poses -> target image, through a soft segmentation and per-limb affine warps.

    Stage A: ResUNet([source RGB, 13 source heatmaps]) -> 9 logits, added to the log prior, softmax -> the soft
    segmentation (background + 8 limbs). Warp: each limb-masked source image by its own transform (8 x 3 channels;
    the background is not warped). Stage C: ResUNet([24 warped, 13 target heatmaps]) -> foreground RGB (tanh) and
    mask (sigmoid). Stage D: ResUNet([background-masked source, background mask, 13 source heatmaps]) -> the
    background (tanh). Output: ``foreground * mask + background * (1 - mask)``.
    """

    def __init__(self, config: NetworkConfig | None = None) -> None:
        super().__init__()
        self.config = config or NetworkConfig()
        self.segment = ResUNet(3 + NUM_GROUPS, 1 + NUM_LIMBS, self.config)
        self.foreground = ResUNet(3 * NUM_LIMBS + NUM_GROUPS, 4, self.config)
        self.background = ResUNet(3 + 1 + NUM_GROUPS, 3, self.config)

    def forward(self, source: torch.Tensor, source_maps: torch.Tensor, target_maps: torch.Tensor,
                log_prior: torch.Tensor, transforms: torch.Tensor) -> GeneratorOutput:
        """source ``(B, 3, H, W)`` in [-1, 1]; heatmaps ``(B, 13, H, W)``; log prior ``(B, 9, H, W)``;
        transforms ``(B, 8, 2, 3)`` (target pixel -> source pixel)."""
        logits = self.segment(torch.cat([source, source_maps], dim=1)) + log_prior
        seg = torch.softmax(logits, dim=1)  # (B, 9, H, W)
        layers = source[:, None] * seg[:, 1:, None]  # (B, 8, 3, H, W)
        warped = warp_layers(layers, transforms)
        b, _, _, h, w = warped.shape
        fg_out = self.foreground(torch.cat([warped.reshape(b, -1, h, w), target_maps], dim=1))
        foreground, mask = torch.tanh(fg_out[:, :3]), torch.sigmoid(fg_out[:, 3:])
        bg_mask = seg[:, :1]
        background = torch.tanh(self.background(torch.cat([source * bg_mask, bg_mask, source_maps], dim=1)))
        image = foreground * mask + background * (1.0 - mask)
        return GeneratorOutput(image, seg, warped, foreground, mask, background)


class ResBlockDown(nn.Module):
    """Spectral-normalised residual block that halves the size by average pooling (BigGAN / SAGAN style)."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.ReLU(), spectral_norm(nn.Conv2d(c_in, c_out, 3, padding=1)), nn.ReLU(),
                                  spectral_norm(nn.Conv2d(c_out, c_out, 3, padding=1)), nn.AvgPool2d(2))
        self.skip = nn.Sequential(spectral_norm(nn.Conv2d(c_in, c_out, 1)), nn.AvgPool2d(2))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.skip(x)


class SelfAttention(nn.Module):
    """SAGAN self-attention; ``gamma`` starts at 0, so the block starts as the identity."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.query = spectral_norm(nn.Conv2d(channels, max(1, channels // 8), 1))
        self.key = spectral_norm(nn.Conv2d(channels, max(1, channels // 8), 1))
        self.value = spectral_norm(nn.Conv2d(channels, channels, 1))
        self.gamma = nn.Parameter(torch.zeros(1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, h, w = x.shape
        q = self.query(x).flatten(2).transpose(1, 2)  # (B, HW, c/8)
        k = self.key(x).flatten(2)  # (B, c/8, HW)
        attn = torch.softmax(q @ k, dim=-1)  # (B, HW, HW)
        v = self.value(x).flatten(2)  # (B, c, HW)
        return x + self.gamma * (v @ attn.transpose(1, 2)).reshape(b, c, h, w)


class Discriminator(nn.Module):
    """Unconditional image critic: 7 ResBlockDown (``ndf`` x 1, 2, 4, 4, self-attention, 8, 8, 8), global average
    pooling, a linear score. Input ``(B, 3, H, W)`` with H and W of at least 128 px; output ``(B,)``."""

    def __init__(self, config: NetworkConfig | None = None) -> None:
        super().__init__()
        ndf = (config or NetworkConfig()).ndf
        widths = [3, ndf, 2 * ndf, 4 * ndf, 4 * ndf, 8 * ndf, 8 * ndf, 8 * ndf]
        blocks: list[nn.Module] = [ResBlockDown(a, b) for a, b in itertools.pairwise(widths)]
        blocks.insert(4, SelfAttention(4 * ndf))  # after the fourth block, at 1/16 of the size
        self.blocks = nn.Sequential(*blocks)
        self.score = spectral_norm(nn.Linear(8 * ndf, 1))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        features = torch.relu(self.blocks(image)).mean(dim=(2, 3))
        return self.score(features)[:, 0]
