"""Keypoint pixels -> rig units on the rig's image plane (X-Z), by shoulder width, the neck on the rig's neck.

Image x (right) maps to +X (the person's left shoulder appears on the image right, and the character's left is
+X); image y (down) maps to −Z. One uniform scale per take: the rig's shoulder width (X-Z distance of its shoulder
joints) over the take's median 2-D shoulder width (a median, so a few bad frames cannot move it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import KeypointError
from ..keypoints import L_SHOULDER, R_SHOULDER
from .rig import RigMeasurements


@dataclass(frozen=True)
class PlaneMap:
    """``X = neck_x + scale·x``, ``Z = neck_z − scale·y``, ``Y = neck_y``.

    Attributes:
        scale: rig units per pixel.
        neck: ``(x, y, z)`` the rig's neck base, where the keypoints' origin (the 2-D neck) goes.
        shoulder_width_px: the take's median 2-D shoulder width the scale came from.
    """

    scale: float
    neck: tuple[float, float, float]
    shoulder_width_px: float

    def to_plane(self, px: np.ndarray) -> np.ndarray:
        """``(..., 2)`` neck-relative pixels -> ``(..., 2)`` rig ``(X, Z)``."""
        px = np.asarray(px, np.float64)
        return np.stack([self.neck[0] + self.scale * px[..., 0], self.neck[2] - self.scale * px[..., 1]], axis=-1)

    def vectors(self, px: np.ndarray) -> np.ndarray:
        """``(..., 2)`` pixel displacements -> ``(..., 2)`` rig ``(X, Z)`` displacements (no origin)."""
        px = np.asarray(px, np.float64)
        return np.stack([self.scale * px[..., 0], -self.scale * px[..., 1]], axis=-1)


def fit_plane_map(keypoints: np.ndarray, rig: RigMeasurements) -> PlaneMap:
    """The :class:`PlaneMap` of a take ``(F, 121, 2)`` onto ``rig``."""
    kp = np.asarray(keypoints, np.float64)
    width = np.linalg.norm(kp[:, L_SHOULDER] - kp[:, R_SHOULDER], axis=-1)
    sw = float(np.median(width))
    if not sw > 1e-6:
        raise KeypointError(f"keypoints: the median shoulder width is {sw} px; the shoulders (points 1 and 4) "
                            "must be apart to scale the take onto the rig")
    return PlaneMap(rig.shoulder_width / sw, rig.neck, sw)


__all__ = ["PlaneMap", "fit_plane_map"]
