"""Image quality figures and losses: L1, SSIM and PSNR on images in [0, 1] (``(B, 3, H, W)``).

SSIM as Wang et al. 2004: an 11-tap Gaussian window of sigma 1.5, C1 = 0.01², C2 = 0.03², averaged over the
channels and the pixels whose window lies inside the image (no padding).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

WINDOW = 11
SIGMA = 1.5
C1, C2 = 0.01**2, 0.03**2


def _window(channels: int, device: torch.device) -> torch.Tensor:
    t = torch.arange(WINDOW, dtype=torch.float32, device=device) - WINDOW // 2
    g = torch.exp(-(t**2) / (2 * SIGMA**2))
    g = g / g.sum()
    return (g[:, None] * g[None, :]).expand(channels, 1, WINDOW, WINDOW).contiguous()


def ssim(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Mean SSIM per image, ``(B, C, H, W)`` x2 in [0, 1] -> ``(B,)`` (1 for equal images)."""
    c = a.shape[1]
    w = _window(c, a.device)

    def blur(x: torch.Tensor) -> torch.Tensor:
        return F.conv2d(x, w, groups=c)

    mu_a, mu_b = blur(a), blur(b)
    var_a = blur(a * a) - mu_a**2
    var_b = blur(b * b) - mu_b**2
    cov = blur(a * b) - mu_a * mu_b
    s = ((2 * mu_a * mu_b + C1) * (2 * cov + C2)) / ((mu_a**2 + mu_b**2 + C1) * (var_a + var_b + C2))
    return s.mean(dim=(1, 2, 3))


def l1(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Mean absolute difference per image, ``(B,)``."""
    return (a - b).abs().mean(dim=(1, 2, 3))


def psnr(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Peak signal-to-noise ratio in dB per image (peak 1), ``(B,)``."""
    mse = ((a - b) ** 2).mean(dim=(1, 2, 3)).clamp_min(1e-10)
    return 10.0 * torch.log10(1.0 / mse)


def unit_range(image: torch.Tensor) -> torch.Tensor:
    """[-1, 1] -> [0, 1] (the renderer's range -> the figures' range), clamped."""
    return ((image + 1.0) * 0.5).clamp(0.0, 1.0)
