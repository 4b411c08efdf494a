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


def l1_div(clips: np.ndarray) -> float:
    """L1Div (EMAGE): per clip, the mean over frames of the summed absolute deviation of every coordinate from the
    clip's own mean pose; averaged over clips and divided by the number of points, so that it reads as pixels per
    keypoint. ``(B, T, K, 2)`` -> float. It measures motion spread within a clip, not diversity across samples."""
    clips = np.asarray(clips, np.float64)
    if clips.ndim != 4 or clips.shape[-1] != 2:
        raise KeypointError(f"L1Div needs (clips, frames, points, 2) arrays, got {clips.shape}")
    dev = np.abs(clips - clips.mean(axis=1, keepdims=True)).sum(axis=(2, 3))  # (B, T)
    return float(dev.mean() / clips.shape[2])


def pairwise_diversity(samples: np.ndarray) -> float:
    """Diversity across samples of the same audio (TalkSHOW): the mean over sample pairs, clips, frames and points
    of the L1 distance ``|Δx| + |Δy|`` between two samples. ``(S, B, T, K, 2)`` with ``S >= 2`` samples -> float
    (pixels per keypoint)."""
    samples = np.asarray(samples, np.float64)
    if samples.ndim != 5 or samples.shape[0] < 2 or samples.shape[-1] != 2:
        raise KeypointError(f"diversity needs (samples >= 2, clips, frames, points, 2) arrays, got {samples.shape}")
    s = samples.shape[0]
    total = [np.abs(samples[i] - samples[j]).sum(axis=-1).mean() for i in range(s) for j in range(i + 1, s)]
    return float(np.mean(total))


def lip_energy_correlation(opening: np.ndarray, audio: np.ndarray, fps: int = 15, sample_rate: int = 16000,
                           floor_db: float = 50.0) -> float:
    """Pearson r of a per-frame mouth opening ``(T,)`` and the speech's frame energy in dB (frame ``f`` = samples
    ``[f·sr // fps, (f+1)·sr // fps)``, floored ``floor_db`` below the loudest frame), over the frames both have."""
    audio = np.asarray(audio, np.float64)
    n = min(len(opening), len(audio) * fps // sample_rate)
    if n < 3:
        raise KeypointError(f"lip-energy correlation needs at least 3 frames, got {n}")
    bounds = np.arange(n + 1) * sample_rate // fps
    cs = np.concatenate([[0.0], np.cumsum(audio * audio)])
    db = 10.0 * np.log10((cs[bounds[1:]] - cs[bounds[:-1]]) / np.diff(bounds) + 1e-12)
    db = np.maximum(db, db.max() - floor_db)
    o = np.asarray(opening, np.float64)[:n]
    if np.std(o) == 0 or np.std(db) == 0:
        return 0.0
    return float(np.corrcoef(o, db)[0, 1])
