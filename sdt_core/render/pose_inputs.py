"""Everything the renderer derives from a (source pose, target pose) pair, in one batch.

The source's side (heatmaps, log prior, hard masks) and the target's heatmaps depend on one pose each, so they
can be computed once per frame (:func:`pose_maps`) and paired later (:func:`pair_inputs`); only the limb
transforms need both poses. Images are RGB tensors ``(B, 3, H, W)`` in [-1, 1] (the reference's range);
:func:`to_tensor` and :func:`to_bgr` convert from and to OpenCV's BGR uint8 images.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from .heatmaps import joint_heatmaps
from .limb_masks import hard_masks, limb_priors, log_prior
from .similarity import limb_transforms

# The coarse warp's masks: the prior's Gaussians this much wider, per limb (head, torso, four arm parts, hands);
# the reference's head and hand priors mark only their centres (docs/preview.md §5).
COARSE_SPREAD = (3.0, 1.5, 1.5, 1.5, 1.5, 1.5, 2.5, 2.5)


@dataclass
class PoseMaps:
    """The per-pose maps of ``B`` poses on an ``H x W`` canvas."""

    points: torch.Tensor  # (B, 122, 2)
    valid: torch.Tensor  # (B, 122) bool
    heatmaps: torch.Tensor  # (B, 13, H, W) joint heatmaps
    log_prior: torch.Tensor  # (B, 9, H, W) log of [background, 8 limb priors]
    hard: torch.Tensor  # (B, 9, H, W) one-hot masks (background first) from the widened prior: a partition

    def select(self, index: list[int]) -> PoseMaps:
        return PoseMaps(self.points[index], self.valid[index], self.heatmaps[index], self.log_prior[index],
                        self.hard[index])


@dataclass
class PoseInputs:
    """The pose side of one renderer pass, ``B`` pairs of ``H x W`` images."""

    source_maps: torch.Tensor  # (B, 13, H, W) source joint heatmaps
    target_maps: torch.Tensor  # (B, 13, H, W) target joint heatmaps
    log_prior: torch.Tensor  # (B, 9, H, W) log of [background, 8 limb priors] at the source
    hard: torch.Tensor  # (B, 9, H, W) one-hot source masks (background first): the coarse warp's partition
    transforms: torch.Tensor  # (B, 8, 2, 3) target pixel -> source pixel, per limb
    usable: torch.Tensor  # (B, 8) bool: the limb has a transform (points valid in both poses)


def pose_maps(points: torch.Tensor, valid: torch.Tensor, size: tuple[int, int], scale: float,
              coarse_spread: float | Sequence[float] = COARSE_SPREAD) -> PoseMaps:
    """Heatmaps, the reference's log prior, and hard masks from the prior widened by ``coarse_spread``."""
    return PoseMaps(points.float(), valid.bool(), joint_heatmaps(points, valid, size, scale),
                    log_prior(limb_priors(points, valid, size, scale)),
                    hard_masks(limb_priors(points, valid, size, scale, coarse_spread)))


def pair_inputs(source: PoseMaps, target_points: torch.Tensor, target_valid: torch.Tensor,
                target_maps: torch.Tensor) -> PoseInputs:
    """Pair ``B`` source poses with ``B`` target poses (their points and heatmaps)."""
    transforms, usable = limb_transforms(source.points, source.valid, target_points, target_valid)
    return PoseInputs(source.heatmaps, target_maps, source.log_prior, source.hard, transforms, usable)


def pose_inputs(source: torch.Tensor, source_valid: torch.Tensor, target: torch.Tensor, target_valid: torch.Tensor,
                size: tuple[int, int], scale: float,
                coarse_spread: float | Sequence[float] = COARSE_SPREAD) -> PoseInputs:
    """Everything for ``(B, 122, 2)`` source and target points (with validity) in one call."""
    src = pose_maps(source, source_valid, size, scale, coarse_spread)
    return pair_inputs(src, target, target_valid, joint_heatmaps(target, target_valid, size, scale))


def to_tensor(bgr: np.ndarray) -> torch.Tensor:
    """OpenCV BGR uint8 ``(H, W, 3)`` -> RGB ``(1, 3, H, W)`` float32 in [-1, 1]."""
    rgb = np.ascontiguousarray(np.asarray(bgr)[..., ::-1])
    return torch.from_numpy(rgb).permute(2, 0, 1)[None].float() / 127.5 - 1.0


def to_bgr(image: torch.Tensor) -> np.ndarray:
    """RGB ``(3, H, W)`` in [-1, 1] -> OpenCV BGR uint8 ``(H, W, 3)``."""
    rgb = ((image.detach().clamp(-1, 1) + 1.0) * 127.5).round().to(torch.uint8).permute(1, 2, 0).cpu().numpy()
    return np.ascontiguousarray(rgb[..., ::-1])
