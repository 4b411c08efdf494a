"""Joint heatmaps: one channel per joint group (13), the sum of a Gaussian at each valid point of the group.

As Pose2Img, a channel sums its points' Gaussians; here the sum is clipped at 1, so every channel lies in
[0, 1] however dense the group (the mouth has 20 points 2 reference pixels wide). A Gaussian is separable, so a
channel is one small matrix product: ``sum_i gy_i(y) gx_i(x) = Gy^T Gx``.
"""

from __future__ import annotations

import torch

from .pose_layout import GROUP_SIGMAS, JOINT_GROUPS


def pixel_grid(size: tuple[int, int], device: torch.device | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixel centre coordinates ``x (1, W)`` and ``y (H, 1)`` of an ``(H, W)`` image (pixel i is at i)."""
    h, w = size
    return (torch.arange(w, dtype=torch.float32, device=device)[None, :],
            torch.arange(h, dtype=torch.float32, device=device)[:, None])


def joint_heatmaps(points: torch.Tensor, valid: torch.Tensor, size: tuple[int, int], scale: float) -> torch.Tensor:
    """Heatmaps of the 13 joint groups.

    Args:
        points: ``(B, 122, 2)`` pixels; valid: ``(B, 122)`` bool; size: ``(H, W)``;
        scale: the person's size relative to the reference's (``pose_layout.person_scale``): widens the Gaussians.

    Returns:
        ``(B, 13, H, W)`` float32 in [0, 1]; a group without valid points is all zero.
    """
    h, w = size
    xs = torch.arange(w, dtype=torch.float32, device=points.device)
    ys = torch.arange(h, dtype=torch.float32, device=points.device)
    channels = []
    for group, sigma in zip(JOINT_GROUPS, GROUP_SIGMAS, strict=True):
        p = points[:, list(group)].float()  # (B, n, 2)
        s2 = 2.0 * (sigma * scale) ** 2
        gx = torch.exp(-((xs - p[..., 0, None]) ** 2) / s2) * valid[:, list(group), None].float()  # (B, n, W)
        gy = torch.exp(-((ys - p[..., 1, None]) ** 2) / s2)  # (B, n, H)
        channels.append(gy.transpose(1, 2) @ gx)  # (B, H, W)
    return torch.stack(channels, dim=1).clamp(max=1.0)
