"""The coarse warp: the renderer without networks, the preview that needs no trained weights.

The source is cut into its 8 limb layers by the hard masks of the mask prior (each pixel goes to the background
or to the one limb whose prior is largest), each layer and its mask is warped by the limb's own similarity
transform, and the layers are painted, torso first and hands last, over the background: the source with the
limbs' pixels filled in from around them (OpenCV's Telea inpainting, once per source).
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

from .pose_layout import PAINT_ORDER
from .warp import warp_layers

INPAINT_RADIUS = 5
MASK_GROW = 3  # px: the inpainted region reaches a little past the limbs, so no edge of them stays behind


def inpaint_background(bgr: np.ndarray, foreground: np.ndarray) -> np.ndarray:
    """The source with its ``foreground (H, W)`` bool pixels filled from around them (BGR uint8)."""
    grown = cv2.dilate(foreground.astype(np.uint8), np.ones((2 * MASK_GROW + 1,) * 2, np.uint8))
    return cv2.inpaint(np.ascontiguousarray(bgr), grown, INPAINT_RADIUS, cv2.INPAINT_TELEA)


def limb_layers(source: torch.Tensor, hard: torch.Tensor) -> torch.Tensor:
    """The source cut into its 8 limb layers: premultiplied colour and alpha, ``(B, 8, 4, H, W)``.

    ``source`` ``(B, 3, H, W)``, ``hard`` ``(B, 9, H, W)`` one-hot masks (background first).
    """
    alpha = hard[:, 1:, None]  # (B, 8, 1, H, W)
    return torch.cat([source[:, None] * alpha, alpha], dim=2)


def paint_layers(layers: torch.Tensor, transforms: torch.Tensor, usable: torch.Tensor,
                 background: torch.Tensor) -> torch.Tensor:
    """Warp each limb layer by its transform and paint them over ``background``, torso first and hands last.

    Limbs without a transform (``usable`` False) or without pixels are left out, and not warped at all.
    """
    out = background
    present = (layers[:, :, 3].flatten(2).amax(dim=2) > 0) & usable  # (B, 8)
    for limb in PAINT_ORDER:
        if not present[:, limb].any():
            continue
        warped = warp_layers(layers[:, limb : limb + 1], transforms[:, limb : limb + 1])[:, 0]  # (B, 4, H, W)
        keep = present[:, limb, None, None, None].float()
        out = out * (1.0 - warped[:, 3:] * keep) + warped[:, :3] * keep
    return out


def coarse_warp(source: torch.Tensor, hard: torch.Tensor, transforms: torch.Tensor, usable: torch.Tensor,
                background: torch.Tensor) -> torch.Tensor:
    """Paint the warped limb layers over ``background``.

    Args:
        source, background: ``(B, 3, H, W)``; hard: ``(B, 9, H, W)`` one-hot source masks (background first);
        transforms: ``(B, 8, 2, 3)``; usable: ``(B, 8)`` (a limb without a transform is left out).

    Returns:
        ``(B, 3, H, W)`` in the images' range.
    """
    return paint_layers(limb_layers(source, hard), transforms, usable, background)
