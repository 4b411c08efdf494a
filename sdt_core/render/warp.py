"""Affine image warps with ``torch.nn.functional.grid_sample``: a correct bilinear sampler.

The matrices map *output* pixels to *input* pixels (inverse warping), in pixel coordinates with pixel i's centre
at i; they are converted to ``grid_sample``'s [-1, 1] coordinates with ``align_corners=True``, where -1 and 1 are
the centres of the first and last pixels. (Pose2Img's own sampler overwrites the y sample coordinate with x, so its
warps are geometrically wrong; ``tests/core/render/test_warp.py`` checks this one against known transforms.)
Outside the input, the sample is 0.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from .heatmaps import pixel_grid


def sample_grid(transforms: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """``(N, 2, 3)`` pixel-space matrices -> ``grid_sample``'s grid ``(N, H, W, 2)`` for an ``(H, W)`` output.

    The input is assumed to be ``(H, W)`` too.
    """
    h, w = size
    x, y = pixel_grid(size, transforms.device)
    xs, ys = x.expand(h, w), y.expand(h, w)
    m = transforms[..., None, None]  # (N, 2, 3, 1, 1)
    src_x = m[:, 0, 0] * xs + m[:, 0, 1] * ys + m[:, 0, 2]  # (N, H, W): x and y each from their own row
    src_y = m[:, 1, 0] * xs + m[:, 1, 1] * ys + m[:, 1, 2]
    return torch.stack([2.0 * src_x / max(w - 1, 1) - 1.0, 2.0 * src_y / max(h - 1, 1) - 1.0], dim=-1)


def warp_affine(images: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Warp ``images (N, C, H, W)`` by ``transforms (N, 2, 3)`` (output pixel -> input pixel), bilinear."""
    grid = sample_grid(transforms.to(images.dtype), (images.shape[-2], images.shape[-1]))
    return F.grid_sample(images, grid, mode="bilinear", padding_mode="zeros", align_corners=True)


def warp_layers(layers: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Warp each limb layer by its own transform: ``(B, L, C, H, W)``, ``(B, L, 2, 3)`` -> ``(B, L, C, H, W)``."""
    b, n, c, h, w = layers.shape
    return warp_affine(layers.reshape(b * n, c, h, w), transforms.reshape(b * n, 2, 3)).reshape(b, n, c, h, w)
