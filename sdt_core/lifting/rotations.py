"""Rotation helpers in rig space (Z up, the character faces −Y, its left is +X), vectorised over leading axes.

Euler convention of the whole lifting package: angles ``(yaw, pitch, roll)`` with

    R = Rz(yaw) · Rx(pitch) · Ry(roll)

(roll applied first, yaw last, about fixed rig axes). In Blender this is ``rotation_mode = 'YXZ'`` with
``rotation_euler = (pitch, roll, yaw)``. With the character facing −Y:

* yaw > 0 turns the face toward the character's left (+X);
* pitch > 0 tips the face down (chin toward the chest);
* roll > 0 tilts the top of the head toward the character's left shoulder (clockwise on the camera image).

Quaternions are ``(w, x, y, z)``, unit length.
"""

from __future__ import annotations

import numpy as np


def _axis_matrices(angle: np.ndarray, axis: int) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros((*np.shape(angle), 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[..., axis, axis] = 1.0
    m[..., i, i], m[..., i, j], m[..., j, i], m[..., j, j] = c, -s, s, c
    return m


def euler_to_matrix(ypr: np.ndarray) -> np.ndarray:
    """``(..., 3)`` (yaw, pitch, roll) radians -> ``(..., 3, 3)`` ``Rz(yaw) Rx(pitch) Ry(roll)``."""
    ypr = np.asarray(ypr, np.float64)
    rz = _axis_matrices(ypr[..., 0], 2)
    rx = _axis_matrices(ypr[..., 1], 0)
    ry = _axis_matrices(ypr[..., 2], 1)
    return rz @ rx @ ry


def matrix_to_euler(r: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation -> ``(..., 3)`` (yaw, pitch, roll) radians; pitch in [−90°, 90°]."""
    r = np.asarray(r, np.float64)
    pitch = np.arcsin(np.clip(r[..., 2, 1], -1.0, 1.0))
    yaw = np.arctan2(-r[..., 0, 1], r[..., 1, 1])
    roll = np.arctan2(-r[..., 2, 0], r[..., 2, 2])
    return np.stack([yaw, pitch, roll], axis=-1)


def matrix_to_quaternion(r: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotation -> ``(..., 4)`` unit quaternion (w, x, y, z) with w >= 0 (Shepperd's method)."""
    r = np.asarray(r, np.float64)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    trace = m00 + m11 + m22
    # Four candidate formulas; use the one with the largest (best-conditioned) square root per element.
    cand = np.stack([trace, m00, m11, m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.zeros((*r.shape[:-2], 4))
    t = np.sqrt(np.maximum(1.0 + 2.0 * np.take_along_axis(cand, k[..., None], -1)[..., 0] - trace, 1e-300))
    # k == 0: w largest
    sel = k == 0
    q[sel, 0] = 0.5 * t[sel]
    q[sel, 1] = (r[sel, 2, 1] - r[sel, 1, 2]) / (2.0 * t[sel])
    q[sel, 2] = (r[sel, 0, 2] - r[sel, 2, 0]) / (2.0 * t[sel])
    q[sel, 3] = (r[sel, 1, 0] - r[sel, 0, 1]) / (2.0 * t[sel])
    for axis in (1, 2, 3):
        sel = k == axis
        i = axis - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        q[sel, axis] = 0.5 * t[sel]
        q[sel, 0] = (r[sel, m, j] - r[sel, j, m]) / (2.0 * t[sel])
        q[sel, 1 + j] = (r[sel, j, i] + r[sel, i, j]) / (2.0 * t[sel])
        q[sel, 1 + m] = (r[sel, m, i] + r[sel, i, m]) / (2.0 * t[sel])
    q = np.where(q[..., :1] < 0.0, -q, q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """``(..., 4)`` quaternion (w, x, y, z), normalised first -> ``(..., 3, 3)``."""
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def euler_to_quaternion(ypr: np.ndarray) -> np.ndarray:
    """``(..., 3)`` (yaw, pitch, roll) -> ``(..., 4)`` (w, x, y, z) of ``Rz(yaw) Rx(pitch) Ry(roll)``."""
    return matrix_to_quaternion(euler_to_matrix(ypr))


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """``(F, ..., 4)`` -> the same rotations with signs chosen so that each track's consecutive quaternions (along
    the first axis) have a dot product >= 0.

    Keyed quaternion F-curves interpolate component-wise; without this a q / −q switch spins the bone. Flipping
    frame ``t`` by the product of the signs of every consecutive dot product up to ``t`` makes each new dot
    product the old one's absolute value (vectorised: no loop over frames).
    """
    q = np.array(q, np.float64, copy=True)
    if len(q) < 2:
        return q
    signs = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0.0, -1.0, 1.0)
    q[1:] *= np.cumprod(signs, axis=0)[..., None]
    return q


def slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Spherical interpolation ``(..., 4)``, ``(..., 4)``, ``u (...)`` in [0, 1] -> unit ``(..., 4)`` (short arc)."""
    q0 = np.asarray(q0, np.float64)
    q1 = np.asarray(q1, np.float64)
    u = np.asarray(u, np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_t = np.sin(theta)
    near = sin_t < 1e-9  # nearly equal: normalised lerp is exact to rounding
    safe = np.where(near, 1.0, sin_t)
    w0 = np.where(near, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    w1 = np.where(near, u, np.sin(u * theta) / safe)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def rodrigues(w: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` (axis × angle) -> ``(..., 3, 3)`` matrices."""
    w = np.asarray(w, np.float64)
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    k = np.zeros((*w.shape[:-1], 3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0, np.sin(safe) / safe)
    b = np.where(small, 0.5, (1.0 - np.cos(safe)) / (safe * safe))
    return np.eye(3) + a * k + b * (k @ k)


__all__ = ["continuous_quaternions", "euler_to_matrix", "euler_to_quaternion", "matrix_to_euler",
           "matrix_to_quaternion", "quaternion_to_matrix", "rodrigues", "slerp"]
