"""The paper's metrics: L2 keypoint distance, normalised lip-sync error E_lip, Fréchet Template Distance.

Poses are point-major ``(..., T, 121, 2)`` arrays in the reference's final space (global, neck-relative pixels
at the common ~316 px shoulder width); FTD compares pose-encoder means of predicted and real clips.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg

from ..errors import KeypointError
from ..keypoints import lip_opening


def _check_pair(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred, gt = np.asarray(pred), np.asarray(gt)
    if pred.shape != gt.shape or pred.ndim < 2 or pred.shape[-1] != 2:
        raise KeypointError(f"metrics need two (..., K, 2) arrays of one shape, got {pred.shape} and {gt.shape}")
    return pred, gt


def l2_per_point(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Euclidean distance per point, ``(..., K, 2)`` -> ``(..., K)``."""
    pred, gt = _check_pair(pred, gt)
    return np.linalg.norm(pred - gt, axis=-1)


def l2_distance(pred: np.ndarray, gt: np.ndarray) -> float:
    """L2: the mean Euclidean distance over every clip, frame and keypoint (face and hands included)."""
    return float(l2_per_point(pred, gt).mean())


def lip_sync_error_per_frame(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """|open_pred - open_gt| per frame after dividing both by the clip's largest real opening (+1e-4).

    Args: ``(B, T, 121, 2)`` final-space poses. Returns ``(B, T)``.
    """
    pred, gt = _check_pair(pred, gt)
    if pred.ndim != 4:
        raise KeypointError(f"lip-sync error needs (clips, frames, 121, 2) arrays, got {pred.shape}")
    open_pred, open_gt = lip_opening(pred), lip_opening(gt)  # (B, T)
    scale = open_gt.max(axis=1, keepdims=True) + 1e-4
    return np.abs(open_pred / scale - open_gt / scale)


def lip_sync_error(pred: np.ndarray, gt: np.ndarray) -> float:
    """E_lip, the normalised lip-sync error: mean of :func:`lip_sync_error_per_frame`."""
    return float(lip_sync_error_per_frame(pred, gt).mean())


def frechet_distance(mu1: np.ndarray, sigma1: np.ndarray, mu2: np.ndarray, sigma2: np.ndarray,
                     eps: float = 1e-6) -> float:
    """‖μ1 − μ2‖² + tr Σ1 + tr Σ2 − 2 tr √(Σ1 Σ2), the real part of the matrix root taken.

    If the root is not finite (singular product), ``eps`` is added to both diagonals and it is retried.
    """
    mu1, mu2 = np.atleast_1d(mu1), np.atleast_1d(mu2)  # kept in their dtype: the reference's float32 Δμ
    sigma1, sigma2 = np.atleast_2d(sigma1), np.atleast_2d(sigma2)
    if mu1.shape != mu2.shape or sigma1.shape != sigma2.shape or sigma1.shape != (mu1.size, mu1.size):
        raise KeypointError(f"Fréchet distance: mismatched shapes {mu1.shape}, {mu2.shape}, {sigma1.shape}, "
                            f"{sigma2.shape}")
    diff = mu1 - mu2
    covmean = linalg.sqrtm(sigma1 @ sigma2)
    if not np.isfinite(covmean).all():
        offset = np.eye(sigma1.shape[0]) * eps
        covmean = linalg.sqrtm((sigma1 + offset) @ (sigma2 + offset))
    covmean = np.real(covmean)
    return float(diff @ diff + np.trace(sigma1) + np.trace(sigma2) - 2 * np.trace(covmean))


def frechet_template_distance(pred_features: np.ndarray, gt_features: np.ndarray) -> float:
    """FTD between two sets of clip embeddings ``(N, D)`` and ``(M, D)`` (pose-encoder means).

    Means are taken in the input dtype and covariances unbiased in float64, as the reference does.
    """
    pred_features, gt_features = np.asarray(pred_features), np.asarray(gt_features)
    for name, feats in (("predicted", pred_features), ("real", gt_features)):
        if feats.ndim != 2 or feats.shape[0] < 2:
            raise KeypointError(f"FTD needs at least two {name} clip embeddings as an (N, D) array, got "
                                f"{feats.shape}")
        if not np.isfinite(feats).all():
            raise KeypointError(f"FTD: the {name} embeddings contain non-finite values")
    if pred_features.shape[1] != gt_features.shape[1]:
        raise KeypointError(f"FTD: embedding sizes differ, {pred_features.shape[1]} and {gt_features.shape[1]}")
    return frechet_distance(pred_features.mean(axis=0), np.cov(pred_features, rowvar=False),
                            gt_features.mean(axis=0), np.cov(gt_features, rowvar=False))
