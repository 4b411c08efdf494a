"""Pose-sequence VAE ("Pose2Pose"): encodes a 64-frame keypoint clip into a 32-d Gaussian and back.

Its encoder gives the features of the Fréchet Template Distance and the templates of template-VAE.
Layer tables: ``shared/notes/sdt_reference.md`` §3.7.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from .config import VAEConfig
from .layers import ConvNormAct, Head1d, upsample_to


@dataclass
class DiagonalGaussian:
    """A batch of diagonal Gaussians, ``mean`` and ``logvar`` of shape ``(B, D)``."""

    mean: torch.Tensor
    logvar: torch.Tensor

    def sample(self, generator: torch.Generator | None = None) -> torch.Tensor:
        eps = torch.randn(self.mean.shape, generator=generator, dtype=self.mean.dtype, device=self.mean.device)
        return self.mean + torch.exp(0.5 * self.logvar) * eps

    def mode(self) -> torch.Tensor:
        return self.mean

    def kl(self) -> torch.Tensor:
        """KL to N(0, I), averaged over every element (the reference's weighting)."""
        return 0.5 * torch.mean(-self.logvar + self.mean.pow(2) + self.logvar.exp() - 1)


def poses_to_channels(poses: torch.Tensor) -> torch.Tensor:
    """``(B, T, 2, K)`` -> ``(B, 2K, T)``, channels 0..K-1 x then K..2K-1 y (the generator's raw layout)."""
    b, t = poses.shape[:2]
    return poses.reshape(b, t, -1).transpose(1, 2)


class PoseEncoder(nn.Module):
    """``(B, T, 2, K)`` -> :class:`DiagonalGaussian` over ``code_dim``; T is 64 for the reference's clips."""

    def __init__(self, cfg: VAEConfig) -> None:
        super().__init__()
        c, n, s = cfg.channels, cfg.norm, cfg.leaky_slope
        layers = [ConvNormAct(2 * cfg.num_points, c, norm=n, leaky_slope=s), ConvNormAct(c, c, norm=n, leaky_slope=s)]
        layers += [ConvNormAct(c, c, downsample=True, norm=n, leaky_slope=s) for _ in range(4)]
        layers.append(ConvNormAct(c, 2 * cfg.code_dim, downsample=True, norm=n, leaky_slope=s))
        self.layers = nn.Sequential(*layers)

    def forward(self, poses: torch.Tensor) -> DiagonalGaussian:
        x = self.layers(poses_to_channels(poses))  # (B, 2D, T/32)
        x = x[:, :, 0]  # the reference resizes to length 1 with nearest: the first step, (B, 2D)
        return DiagonalGaussian(mean=x[:, 0::2], logvar=x[:, 1::2])


class PoseDecoder(nn.Module):
    """Code ``(B, D)`` -> ``(B, 64, 2, K)``: five (upsample x2, conv) stages from length 2, then the head."""

    def __init__(self, cfg: VAEConfig) -> None:
        super().__init__()
        c, n, s = cfg.channels, cfg.norm, cfg.leaky_slope
        self.cfg = cfg
        self.up = nn.ModuleList(
            [ConvNormAct(cfg.code_dim, c, norm=n, leaky_slope=s)]
            + [ConvNormAct(c, c, norm=n, leaky_slope=s) for _ in range(4)]
        )
        self.head = Head1d(c, 2 * cfg.num_points, norm=n, leaky_slope=s)

    def forward(self, code: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(code[:, :, None], size=2, mode="nearest")  # (B, D, 2)
        for layer in self.up:  # lengths 4, 8, 16, 32, 64
            x = layer(upsample_to(x, 2 * x.shape[-1]))
        raw = self.head(x)  # (B, 2K, 64)
        b, _, t = raw.shape
        return raw.permute(0, 2, 1).reshape(b, t, 2, self.cfg.num_points)  # (B, T, 2, K)


class PoseVAE(nn.Module):
    """Encoder + decoder. Training loss: L1 reconstruction + 0.1 · KL (the reference's weights)."""

    def __init__(self, cfg: VAEConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.encoder = PoseEncoder(cfg)
        self.decoder = PoseDecoder(cfg)

    def forward(self, poses: torch.Tensor, generator: torch.Generator | None = None
                ) -> tuple[torch.Tensor, DiagonalGaussian]:
        posterior = self.encoder(poses)
        z = posterior.sample(generator) if self.training else posterior.mode()
        return self.decoder(z), posterior
