"""Limb masks: an oriented Gaussian prior per limb, the log prior the network starts from, and hard masks.

Per limb (``pose_layout.LIMBS``): a Gaussian centred at the mean of the limb's points, its long axis from the
limb's first point to its second, with variance ``max(5, |p1 - p0|² / 1.5)`` along the axis and
``LIMB_SIGMA_PERP²`` across (reference pixels, times the person's scale), normalised to a peak of 1. The background
is ``1 - max`` over the limbs. A limb with any of its points invalid gets no mask.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from .heatmaps import pixel_grid
from .pose_layout import LIMB_SIGMA_PERP, LIMBS

LOG_EPS = 1e-10


def limb_spreads(spread: float | Sequence[float]) -> tuple[float, ...]:
    """One widening factor per limb from one for all or a sequence of 8."""
    values = (float(spread),) * len(LIMBS) if isinstance(spread, int | float) else tuple(map(float, spread))
    if len(values) != len(LIMBS) or not all(v > 0 for v in values):
        raise ValueError(f"spread: expected one positive factor or {len(LIMBS)}, got {spread!r}")
    return values


def limb_priors(points: torch.Tensor, valid: torch.Tensor, size: tuple[int, int], scale: float,
                spread: float | Sequence[float] = 1.0) -> torch.Tensor:
    """``points (B, 122, 2)``, ``valid (B, 122)`` -> the 8 limbs' oriented-Gaussian priors ``(B, 8, H, W)``.

    ``spread`` widens the Gaussians (both axes) by that factor, one for all limbs or one per limb: 1 is the
    reference's prior, which marks the core of each limb for the network to grow from; the coarse warp, which has
    no network, uses wider masks.
    """
    x, y = pixel_grid(size, points.device)
    masks = []
    for limb, perp, widen in zip(LIMBS, LIMB_SIGMA_PERP, limb_spreads(spread), strict=True):
        p = points[:, list(limb)].float()  # (B, n, 2)
        ok = valid[:, list(limb)].all(dim=1).float()  # (B,)
        centre = p.mean(dim=1)  # (B, 2)
        axis = p[:, 1] - p[:, 0]
        length2 = (axis**2).sum(dim=1)
        u = axis / length2.clamp_min(1e-12).sqrt()[:, None]  # unit axis (B, 2)
        u = torch.where(length2[:, None] > 1e-12, u, torch.tensor([1.0, 0.0], device=points.device))
        var_along = torch.clamp(length2 / 1.5, min=5.0 * scale**2) * widen**2  # the floor of 5 px², rescaled
        var_perp = (perp * scale * widen) ** 2
        dx, dy = x - centre[:, 0, None, None], y - centre[:, 1, None, None]  # (B, H, W)
        along = dx * u[:, 0, None, None] + dy * u[:, 1, None, None]
        across = -dx * u[:, 1, None, None] + dy * u[:, 0, None, None]
        g = torch.exp(-0.5 * (along**2 / var_along[:, None, None] + across**2 / var_perp))
        masks.append(g * ok[:, None, None])
    return torch.stack(masks, dim=1)


def with_background(priors: torch.Tensor) -> torch.Tensor:
    """``(B, 8, H, W)`` limb priors -> ``(B, 9, H, W)``: channel 0 the background ``1 - max``, then the limbs."""
    background = 1.0 - priors.amax(dim=1, keepdim=True)
    return torch.cat([background, priors], dim=1)


def log_prior(priors: torch.Tensor) -> torch.Tensor:
    """The segmentation's prior logits ``(B, 9, H, W)``: ``log([background, limbs] + 1e-10)``."""
    return torch.log(with_background(priors) + LOG_EPS)


def hard_masks(priors: torch.Tensor) -> torch.Tensor:
    """One-hot ``(B, 9, H, W)``: each pixel belongs to the largest of background and limbs (a partition)."""
    stacked = with_background(priors)
    return torch.nn.functional.one_hot(stacked.argmax(dim=1), stacked.shape[1]).permute(0, 3, 1, 2).float()
