"""Head rotation from the face points: a generic 3-D face fitted to the 2-D face-70 points of every frame.

The template (:data:`FACE_TEMPLATE`) is written here in rig axes (X = the face's left, Y = back, Z = up, origin the
nose tip) and *head units* (1 = the outer-eye-corner width, exocanthion to exocanthion, about 90 mm in adults). Its
proportions are rounded adult averages of the kind tabulated by Farkas ("Anthropometry of the Head and Face", 1994):
ex–ex ≈ 90 mm, en–en ≈ 32 mm, mouth width ≈ 50 mm, eye corners ≈ 34 mm above and 24–32 mm behind the nose tip,
mouth corners ≈ 32 mm below and 28 mm behind it, chin ≈ 68 mm below it (rounded; not re-checked against the
tables here). The six points nose tip, chin, eye outer corners and mouth corners are close to the generic model
widely used in OpenCV head-pose tutorials (S. Mallick, "Head Pose Estimation using OpenCV and Dlib", LearnOpenCV
2016) once its eye width is scaled to 90 mm (its mouth is ~10 mm wider). It is a
*generic* face: individual faces differ by several millimetres, which biases absolute angles by a few degrees, and
that bias cancels when the rotation is taken relative to the take's neutral pose.

Fit: only points that move with the skull (:data:`FIT_POINTS`: nose bridge, nose base, eye corners) are used; the
chin, lips and mouth corners move with the jaw and would turn every opening of the mouth into a nod. Two solvers:

* numpy (always, and the fallback when ``cv2`` cannot be imported, e.g. inside Blender): weak perspective
  (scaled orthographic). Least-squares affine camera, nearest scaled rotation (SVD), then Gauss–Newton on the
  rotation and scale. Also gives the face scale (pixels per head unit) that the face signals use.
* ``cv2.solvePnP`` (iterative, started from the numpy solution): full perspective with a pinhole camera whose
  focal length puts the face :data:`CAMERA_DISTANCE` head units away (about 1.8 m) and whose principal point is
  the face's centroid in that frame (the keypoints are neck-relative; the true image centre is unknown).

Rotations are then made relative to the neutral pose (component-wise median of the take's yaw, pitch and roll) and
clamped to :data:`HEAD_LIMITS_DEG`. Conventions: :mod:`.rotations`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from ..errors import KeypointError
from ..keypoints import FACE_OFFSET
from .inputs import interpolate_invalid
from .rotations import euler_to_matrix, matrix_to_euler, rodrigues

_MM_PER_HEAD_UNIT: Final = 90.0
_TEMPLATE_MM: Final = {
    # face-70 index: (X left, Y back, Z up) mm from the nose tip
    8: (0.0, 20.0, -68.0),  # chin (menton)
    27: (0.0, 18.0, 36.0),  # top of the nose bridge (near nasion)
    28: (0.0, 12.0, 24.0),
    29: (0.0, 6.0, 12.0),
    30: (0.0, 0.0, 0.0),  # nose tip (pronasale)
    31: (-13.0, 16.0, -9.0),  # nose base, right to left
    32: (-7.0, 14.0, -11.0),
    33: (0.0, 13.0, -12.0),  # subnasale
    34: (7.0, 14.0, -11.0),
    35: (13.0, 16.0, -9.0),
    36: (-45.0, 32.0, 34.0),  # right eye, outer corner (exocanthion)
    39: (-16.0, 24.0, 34.0),  # right eye, inner corner (endocanthion)
    42: (16.0, 24.0, 34.0),  # left eye, inner corner
    45: (45.0, 32.0, 34.0),  # left eye, outer corner
    48: (-25.0, 28.0, -32.0),  # right mouth corner (cheilion)
    54: (25.0, 28.0, -32.0),  # left mouth corner
}
FACE_TEMPLATE: Final = {k: tuple(c / _MM_PER_HEAD_UNIT for c in v) for k, v in _TEMPLATE_MM.items()}
FIT_POINTS: Final = (27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 39, 42, 45)  # face-70 indices that move with the skull
CAMERA_DISTANCE: Final = 20.0  # head units from the camera to the face (cv2 solver and its test projections)
HEAD_LIMITS_DEG: Final = (70.0, 45.0, 40.0)  # |yaw|, |pitch|, |roll| limits of the relative rotation
GN_ITERATIONS: Final = 8

# Rig axes -> camera axes (x right, y down, z away from the camera): x = X, y = −Z, z = Y.
RIG_TO_CAMERA: Final = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class HeadPose:
    """Absolute per-frame head pose from the face points.

    Attributes:
        rotation: ``(F, 3, 3)`` head rotation in rig space (identity = facing the camera, −Y).
        scale: ``(F,)`` face scale, pixels per head unit (from the weak-perspective fit).
        valid: ``(F,)`` bool; invalid frames (degenerate face) hold interpolated values.
        method: ``"cv2"`` or ``"numpy"``, the solver that produced ``rotation``.
    """

    rotation: np.ndarray
    scale: np.ndarray
    valid: np.ndarray
    method: str


def template_points(indices: tuple[int, ...] = FIT_POINTS) -> np.ndarray:
    """``(K, 3)`` template coordinates (head units, rig axes) of face-70 ``indices``."""
    return np.array([FACE_TEMPLATE[i] for i in indices], np.float64)


def _skew(x: np.ndarray) -> np.ndarray:
    k = np.zeros((*x.shape[:-1], 3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -x[..., 2], x[..., 1], -x[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = x[..., 2], -x[..., 1], x[..., 0]
    return k


def solve_weak_perspective(image: np.ndarray, model: np.ndarray,
                           iterations: int = GN_ITERATIONS) -> tuple[np.ndarray, np.ndarray]:
    """Scaled-orthographic pose of a rigid 3-D point set in every frame.

    Args:
        image: ``(F, K, 2)`` observed points, pixels (x right, y down).
        model: ``(K, 3)`` model points in the model's own frame.
        iterations: Gauss–Newton steps after the closed-form start.

    Returns:
        ``(rotation (F, 3, 3), scale (F,))``: ``image ≈ scale · (rotation @ model)[:2] + t``, the rotation taking
        model axes to camera axes (x right, y down, z away). A degenerate frame has scale 0.
    """
    x = np.asarray(image, np.float64)
    x = x - x.mean(axis=1, keepdims=True)  # (F, K, 2)
    m = np.asarray(model, np.float64)
    m = m - m.mean(axis=0)  # (K, 3)
    affine = np.einsum("fkd,ke->fde", x, m) @ np.linalg.inv(m.T @ m)  # (F, 2, 3)
    u, s, vt = np.linalg.svd(affine)
    rows = u @ vt[:, :2, :]  # (F, 2, 3): nearest orthonormal rows
    rot = np.concatenate([rows, np.cross(rows[:, 0], rows[:, 1])[:, None, :]], axis=1)
    scale = s.mean(axis=1)
    skew_m = _skew(m)  # (K, 3, 3)
    for _ in range(iterations):
        pm = np.einsum("fij,kj->fki", rot[:, :2], m)  # (F, K, 2)
        scale = np.sum(x * pm, axis=(1, 2)) / np.maximum(np.sum(pm * pm, axis=(1, 2)), 1e-300)
        resid = x - scale[:, None, None] * pm
        jac = -scale[:, None, None, None] * np.einsum("fij,kjl->fkil", rot[:, :2], skew_m)  # (F, K, 2, 3)
        jtj = np.einsum("fkia,fkib->fab", jac, jac) + 1e-9 * np.eye(3)
        jtr = np.einsum("fkia,fki->fa", jac, resid)
        step = np.linalg.solve(jtj, jtr[..., None])[..., 0]
        rot = rot @ rodrigues(step)
    pm = np.einsum("fij,kj->fki", rot[:, :2], m)
    scale = np.sum(x * pm, axis=(1, 2)) / np.maximum(np.sum(pm * pm, axis=(1, 2)), 1e-300)
    return rot, np.where(np.isfinite(scale) & (scale > 0.0), scale, 0.0)


def _solve_perspective_cv2(image: np.ndarray, model: np.ndarray, start: np.ndarray, scale: np.ndarray,
                           valid: np.ndarray) -> np.ndarray | None:
    """``cv2.solvePnP`` refinement of ``start (F, 3, 3)`` (camera-from-model), or None where cv2 is not importable.

    The only place the package touches OpenCV. Each frame starts from its own weak-perspective solution (not the
    previous frame's result), so identical frames give identical rotations.
    """
    try:
        import cv2
    except ImportError:
        return None
    m = np.ascontiguousarray(model - model.mean(axis=0), np.float64)
    out = start.copy()
    for f in np.flatnonzero(valid):
        pts = np.ascontiguousarray(image[f], np.float64)
        centre = pts.mean(axis=0)
        focal = float(scale[f]) * CAMERA_DISTANCE
        camera = np.array([[focal, 0.0, centre[0]], [0.0, focal, centre[1]], [0.0, 0.0, 1.0]])
        rvec, _ = cv2.Rodrigues(start[f])
        tvec = np.array([[0.0], [0.0], [CAMERA_DISTANCE]])
        # OpenCV's stubs leave out that distCoeffs may be None (no distortion), which cv2 accepts.
        ok, rvec, _tvec = cv2.solvePnP(m, pts, camera, None, rvec, tvec,  # type: ignore[call-overload]
                                       useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
        if ok and np.all(np.isfinite(rvec)):
            out[f] = cv2.Rodrigues(rvec)[0]
    return out


def estimate_head_pose(keypoints: np.ndarray, *, method: str = "auto",
                       points: tuple[int, ...] = FIT_POINTS) -> HeadPose:
    """Absolute head rotation per frame from ``(F, 121, 2)`` keypoints.

    Args:
        method: ``"auto"`` or ``"cv2"`` (cv2 when importable, else numpy; :attr:`HeadPose.method` tells which
            ran), or ``"numpy"``.
        points: face-70 indices to fit (keys of :data:`FACE_TEMPLATE`); the default leaves out the jaw's points.
    """
    if method not in ("auto", "cv2", "numpy"):
        raise KeypointError(f"head pose method must be 'auto', 'cv2' or 'numpy', got {method!r}")
    kp = np.asarray(keypoints, np.float64)
    unknown = sorted(set(points) - set(FACE_TEMPLATE))
    if unknown or len(points) < 4:
        raise KeypointError(f"head fit points must be at least 4 of {sorted(FACE_TEMPLATE)}; got {points}")
    model = template_points(tuple(points))
    image = kp[:, [FACE_OFFSET + i for i in points]]  # (F, K, 2)
    rot_cam, scale = solve_weak_perspective(image, model)
    spread = np.sqrt(np.mean(np.sum((image - image.mean(axis=1, keepdims=True)) ** 2, axis=-1), axis=1))
    valid = (scale > 1e-6) & (spread > 1e-6)
    used = "numpy"
    if method != "numpy":
        refined = _solve_perspective_cv2(image, model, rot_cam, scale, valid)
        if refined is not None:
            rot_cam, used = refined, "cv2"
    rotation = RIG_TO_CAMERA.T @ rot_cam  # camera-from-rig-model -> rig-space head rotation
    if not valid.any():
        return HeadPose(np.broadcast_to(np.eye(3), rotation.shape).copy(), scale, valid, used)
    if not valid.all():
        euler = interpolate_invalid(np.unwrap(matrix_to_euler(rotation), axis=0), valid)
        rotation = euler_to_matrix(euler)
        scale = interpolate_invalid(scale, valid)
    return HeadPose(rotation, scale, valid, used)


def relative_rotation(pose: HeadPose) -> tuple[np.ndarray, np.ndarray]:
    """``(relative (F, 3) yaw/pitch/roll radians, neutral (3,) absolute yaw/pitch/roll)``, not yet clamped.

    The neutral pose is the component-wise median of the valid frames' angles; the relative rotation is
    ``R_neutral⁻¹ · R_t`` (the motion in the head's own frame, which a rest-facing rig head applies directly).
    """
    euler = matrix_to_euler(pose.rotation)
    valid = pose.valid if pose.valid.any() else np.ones(len(euler), bool)
    neutral = np.median(np.unwrap(euler, axis=0)[valid], axis=0)
    neutral = np.angle(np.exp(1j * neutral))
    rel = np.swapaxes(euler_to_matrix(neutral), -1, -2)[None] @ pose.rotation
    return matrix_to_euler(rel), neutral


def clamp_head(euler: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clamp ``(F, 3)`` yaw/pitch/roll to :data:`HEAD_LIMITS_DEG`: ``(clamped, was_clamped (F, 3) bool)``."""
    lim = np.deg2rad(np.asarray(HEAD_LIMITS_DEG))
    out = np.clip(euler, -lim, lim)
    return out, out != euler


def project_face(rotation: np.ndarray, scale: float, centre: np.ndarray, *,
                 distance: float | None = CAMERA_DISTANCE) -> tuple[np.ndarray, tuple[int, ...]]:
    """Project the template under head rotations: ``((F, K, 2) pixels, face-70 indices)`` (tests, figures).

    Args:
        rotation: ``(F, 3, 3)`` rig-space head rotations.
        scale: pixels per head unit at the face's distance.
        centre: ``(2,)`` or ``(F, 2)`` image position of the centroid of the :data:`FIT_POINTS`, which is also where
            the pinhole camera looks (as the cv2 solver assumes).
        distance: camera distance in head units for a pinhole projection, or None for orthographic.
    """
    idx = tuple(sorted(FACE_TEMPLATE))
    p = template_points(idx) - template_points().mean(axis=0)  # (K, 3) about the fit centroid
    cam = np.einsum("ij,fjk,nk->fni", RIG_TO_CAMERA, np.asarray(rotation, np.float64), p)  # (F, K, 3)
    depth = 1.0 if distance is None else distance / (distance + cam[..., 2:3])  # pinhole: nearer is larger
    xy = scale * cam[..., :2] * depth
    return xy + np.asarray(centre, np.float64).reshape(-1, 1, 2), idx


__all__ = ["CAMERA_DISTANCE", "FACE_TEMPLATE", "FIT_POINTS", "HEAD_LIMITS_DEG", "HeadPose", "clamp_head",
           "estimate_head_pose", "project_face", "relative_rotation", "solve_weak_perspective", "template_points"]
