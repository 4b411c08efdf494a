"""Per-limb similarity transforms, least squares from the target pose to the source pose (inverse warping).

For each limb, the 2x3 matrix ``A = [[a, -b, tx], [b, a, ty]]`` (rotation, uniform scale, translation; no
reflection) that best maps the limb's target points onto its source points: a target pixel ``q`` shows the source
pixel ``A [q, 1]``. Points valid in both poses take part; one such point gives a translation, none leaves the limb
without a transform (``usable`` False; its layer is then empty).
"""

from __future__ import annotations

import torch

from .pose_layout import LIMBS

MIN_SPREAD = 1e-6  # px²: below this the target points are one point, and only a translation is defined


def fit_similarity(target: torch.Tensor, source: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Weighted least-squares similarity ``target -> source``.

    Args:
        target, source: ``(N, n, 2)`` points; weight: ``(N, n)`` (1 for points that count, 0 for the rest).

    Returns:
        ``(N, 2, 3)`` matrices; identity where no point counts.
    """
    w = weight.float()
    total = w.sum(dim=1).clamp_min(1e-12)  # (N,)
    mt = (w[..., None] * target).sum(dim=1) / total[:, None]  # (N, 2) weighted means
    ms = (w[..., None] * source).sum(dim=1) / total[:, None]
    t, s = target - mt[:, None], source - ms[:, None]
    spread = (w * (t**2).sum(dim=-1)).sum(dim=1)  # (N,)
    dot = (w * (t[..., 0] * s[..., 0] + t[..., 1] * s[..., 1])).sum(dim=1)
    cross = (w * (t[..., 0] * s[..., 1] - t[..., 1] * s[..., 0])).sum(dim=1)
    spread_ok = spread > MIN_SPREAD
    a = torch.where(spread_ok, dot / spread.clamp_min(MIN_SPREAD), torch.ones_like(dot))
    b = torch.where(spread_ok, cross / spread.clamp_min(MIN_SPREAD), torch.zeros_like(cross))
    tx = ms[:, 0] - (a * mt[:, 0] - b * mt[:, 1])
    ty = ms[:, 1] - (b * mt[:, 0] + a * mt[:, 1])
    out = torch.stack([torch.stack([a, -b, tx], dim=1), torch.stack([b, a, ty], dim=1)], dim=1)
    identity = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], dtype=out.dtype, device=out.device)
    return torch.where((weight.sum(dim=1) > 0)[:, None, None], out, identity)


def limb_transforms(source: torch.Tensor, source_valid: torch.Tensor, target: torch.Tensor,
                    target_valid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The 8 limbs' transforms ``(B, 8, 2, 3)`` (target pixel -> source pixel) and ``usable (B, 8)``.

    ``source``/``target`` are ``(B, 122, 2)`` pixels with ``(B, 122)`` validity. (The reference stacks the same
    matrices as ``(2, 3, 8)`` per sample.)
    """
    transforms, usable = [], []
    for limb in LIMBS:
        idx = list(limb)
        both = source_valid[:, idx] & target_valid[:, idx]  # (B, n)
        transforms.append(fit_similarity(target[:, idx].float(), source[:, idx].float(), both.float()))
        usable.append(both.any(dim=1))
    return torch.stack(transforms, dim=1), torch.stack(usable, dim=1)
