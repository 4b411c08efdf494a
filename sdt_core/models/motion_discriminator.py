"""Speech2Gesture's adversarial motion discriminator: a 1-D conv net scoring patches of frame differences.

It sees *motion*, the differences of consecutive frames ``(B, T-1, 2, K)``, not poses, so it judges how the
keypoints move (the jitter and the beat of real gestures) rather than where they are. Layer table:
``shared/notes/sdt_reference.md`` §3.9 (the reference's ``PoseSequenceDiscriminator`` with its s2g settings).
Trained with the least-squares GAN loss (LSGAN), weight 0.1, beside the L1 regression.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .baseline_configs import MotionDiscriminatorConfig
from .layers import ConvNormAct


class MotionDiscriminator(nn.Module):
    """Poses ``(B, T, 2, K)`` -> per-patch realness scores ``(B, P)``; P = 15 for the 64-frame clips."""

    def __init__(self, num_points: int, cfg: MotionDiscriminatorConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or MotionDiscriminatorConfig()
        c1, c2, c3 = cfg.channels
        n, s = cfg.norm, cfg.leaky_slope
        self.layers = nn.Sequential(
            ConvNormAct(2 * num_points, c1, downsample=True, norm=n, leaky_slope=s),  # T-1 = 63 -> 31
            ConvNormAct(c1, c2, downsample=True, norm=n, leaky_slope=s),  # 31 -> 15
            ConvNormAct(c2, c3, norm=n, leaky_slope=s),  # 15 -> 15
        )
        self.out = nn.Conv1d(c3, 1, kernel_size=3, stride=1, padding=1, bias=True)

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        b, t = poses.shape[:2]
        x = poses.reshape(b, t, -1).transpose(1, 2)  # (B, 2K, T), channels 0..K-1 x then y
        if self.cfg.motion:
            x = x[:, :, 1:] - x[:, :, :-1]  # (B, 2K, T-1) frame differences
        return self.out(self.layers(x)).squeeze(1)  # (B, P)


def lsgan_generator_loss(fake_scores: torch.Tensor) -> torch.Tensor:
    """The generator's LSGAN term: mean squared distance of the fake patches' scores from 1 ("real")."""
    return F.mse_loss(fake_scores, torch.ones_like(fake_scores))


def lsgan_discriminator_loss(real_scores: torch.Tensor, fake_scores: torch.Tensor) -> torch.Tensor:
    """The discriminator's LSGAN loss: real patches towards 1, fake ones towards 0 (summed, as the reference)."""
    return F.mse_loss(real_scores, torch.ones_like(real_scores)) + \
        F.mse_loss(fake_scores, torch.zeros_like(fake_scores))
