"""Finger curl per joint from the 21 hand points, by fitting a small 3-D hand model to the 2-D points.

The bend angle between two 2-D finger segments says little on its own: a finger curling toward the camera looks
straight but short, one curling sideways looks bent at full length. So the estimator reasons in 3-D:

1. **Palm pose.** The wrist and the four knuckles (hand points 0, 5, 9, 13, 17) are treated as a planar template
   (:data:`HAND_TEMPLATE`, right hand; the left hand is its mirror). A least-squares 2×2 affine map from the template
   plane to the image gives the scaled-orthographic palm rotation in closed form, up to the classic two-fold
   ambiguity of a planar object: the palm tilted one way or the mirror way (the palm normal's depth sign, i.e.
   palm or back of the hand toward the camera, is *not* ambiguous: it is the sign of the affine determinant).
2. **Finger fit.** Each finger is a planar chain rooted at its observed knuckle, curling from its rest direction
   (wrist → knuckle, in the palm plane) toward the palm normal. Two parameters per finger: MCP flexion
   ``a ∈ [0, 90°]`` and PIP flexion ``b ∈ [0, 100°]``, with DIP ``= 2/3 · b`` (the DIP-PIP coupling used in hand
   animation since Rijpkema & Girard, SIGGRAPH 1991). The thumb (points 1-4) curls across the palm with one
   parameter ``c ∈ [0, 1]`` scaling (CMC, MCP, IP) = (40°, 55°, 75°), a modelling choice rather than a measured
   coupling. Parameters are found by a 17 × 17 grid search (21 values for the thumb) and three 5 × 5 refinements
   that halve the step (final step about 0.7°), minimising the 2-D error of the PIP, DIP and tip points in palm
   lengths. The grid search is over the whole take at once: a Viterbi path through each frame's lowest local
   minima of the grid (:data:`CURL_MINIMA`) that also pays :data:`W_CURL_STEP` per grid step a parameter moves
   from one frame to the next. A finger seen short in 2-D can
   be curled at its base or at its middle joint, and fitted frame by frame the fit took one, then the other (a
   pinky's base joint went 90°, 59°, 9°, 0° in three frames while its middle joint went the other way).
3. **Mirror choice.** Curled fingers project differently under the two palm solutions, so the fit error picks
   one; a Viterbi pass over the take keeps the choice continuous (switching costs the jump of the palm normal, and
   is free where the two solutions coincide).

Outputs are ``(F, 5, 3)`` radians, fingers (thumb, index, middle, ring, pinky) × joints (MCP, PIP, DIP) — for the
thumb (CMC, MCP, IP) — all within :data:`FINGER_MAX_DEG` / :data:`THUMB_MAX_DEG`. Limits, honestly: the model has no
finger spread, no thumb opposition beyond its one curl path, and a generic hand shape (a speaker's fingers that are
longer or shorter than the template relative to the palm read as slightly straighter or more curled); when the palm
is edge-on to the camera the fit has little to go on. A hand whose points collapse (undetected, < 2 % of the
shoulder width) is *missing*: its curls are interpolated from the neighbouring frames (straight if never seen).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from .inputs import interpolate_invalid
from .viterbi import FORBIDDEN, viterbi

FINGERS: Final = ("thumb", "index", "middle", "ring", "pinky")
JOINTS: Final = ("MCP", "PIP", "DIP")  # thumb: CMC, MCP, IP
FINGER_MAX_DEG: Final = (90.0, 100.0, 80.0)
THUMB_MAX_DEG: Final = (40.0, 55.0, 75.0)
DIP_PIP_RATIO: Final = 2.0 / 3.0
MIN_PALM_FRACTION: Final = 0.02  # palm scale below this fraction of the shoulder width = hand missing
W_PALM_SWITCH: Final = 0.5  # Viterbi cost per unit jump of the palm normal between frames
# Cost per coarse grid step (about 6° of MCP or PIP flexion, 5 % of the thumb's curl) that a finger's parameter
# moves between two frames, against its squared fit error in palm lengths (see step 2 of the docstring).
W_CURL_STEP: Final = 0.005
CURL_MINIMA: Final = 4  # the local minima of a frame's error grid that the path chooses among
FINGER_GRID: Final = (17, 17)  # coarse grid of (MCP, PIP) flexion; the thumb uses 21 values
REFINEMENTS: Final = 3  # 5 × 5 local grids, each halving the step
CHUNK_FRAMES: Final = 256  # frames fitted at once (memory ~10 MB per chunk)

# Right-hand template, palm-length units (wrist to middle knuckle = 1): x toward the thumb (radial), y toward the
# fingers (distal), z out of the palm (palmar). Rounded adult proportions (knuckle spacing ~2 cm, phalanges
# proximal:middle:distal ≈ 1 : 0.6 : 0.5 on a ~9 cm palm) of the kind hand-anthropometry studies report (e.g.
# Buryanov & Kotiuk, Int. J. Morphol. 2010); not re-measured here. The distal length runs to the fingertip keypoint,
# so it includes the pad.
_KNUCKLES: Final = {5: (0.26, 0.96), 9: (0.0, 1.0), 13: (-0.21, 0.95), 17: (-0.40, 0.86)}
_PHALANGES: Final = {"index": (0.44, 0.26, 0.23), "middle": (0.50, 0.31, 0.26), "ring": (0.47, 0.30, 0.24),
                     "pinky": (0.37, 0.20, 0.22)}
_THUMB_CMC: Final = (0.22, 0.24, 0.05)  # hand point 1 (only the synthetic hand uses it; the fit roots at the observed)
_THUMB_LENGTHS: Final = (0.45, 0.34, 0.30)  # CMC -> MCP -> IP -> tip
_THUMB_REST: Final = (0.55, 0.75, 0.35)  # direction from the CMC joint, right hand
_THUMB_CURL_TOWARD: Final = (-0.6, 0.0, 0.8)  # across the palm and out of it
HAND_TEMPLATE: Final = {"knuckles": _KNUCKLES, "phalanges": _PHALANGES, "thumb_cmc": _THUMB_CMC,
                        "thumb_lengths": _THUMB_LENGTHS,
                        "thumb_rest": _THUMB_REST, "thumb_curl_toward": _THUMB_CURL_TOWARD}
_PALM_POINTS: Final = (0, 5, 9, 13, 17)
_CHAINS: Final = {"thumb": (1, 2, 3, 4), "index": (5, 6, 7, 8), "middle": (9, 10, 11, 12),
                  "ring": (13, 14, 15, 16), "pinky": (17, 18, 19, 20)}


@dataclass(frozen=True)
class HandFit:
    """Finger curls of one hand over a take.

    Attributes:
        curl: ``(F, 5, 3)`` radians (thumb, index, middle, ring, pinky) × (MCP, PIP, DIP).
        valid: ``(F,)`` bool, False where the hand was missing (curls interpolated).
        palm_normal: ``(F, 3)`` unit palm normal in camera axes (x right, y down, z away from the camera).
        error: ``(F,)`` RMS 2-D fit error of the finger points, in palm lengths.
    """

    curl: np.ndarray
    valid: np.ndarray
    palm_normal: np.ndarray
    error: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _finger_model(mirror: bool) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per finger: ``(rest direction (3,), curl direction (3,), segment lengths (3,))`` in the hand frame."""
    sx = -1.0 if mirror else 1.0
    out = {}
    for name, idx in (("index", 5), ("middle", 9), ("ring", 13), ("pinky", 17)):
        x, y = _KNUCKLES[idx]
        out[name] = (_unit(np.array([sx * x, y, 0.0])), np.array([0.0, 0.0, 1.0]), np.array(_PHALANGES[name]))
    rest = _unit(np.array([sx * _THUMB_REST[0], _THUMB_REST[1], _THUMB_REST[2]]))
    toward = np.array([sx * _THUMB_CURL_TOWARD[0], _THUMB_CURL_TOWARD[1], _THUMB_CURL_TOWARD[2]])
    toward = _unit(toward - np.dot(toward, rest) * rest)
    out["thumb"] = (rest, toward, np.array(_THUMB_LENGTHS))
    return out


def _joint_angles(name: str, params: np.ndarray) -> np.ndarray:
    """``(..., 2)`` fit parameters -> ``(..., 3)`` joint angles (radians); thumb uses ``params[..., 0]`` only."""
    if name == "thumb":
        return params[..., :1] * np.deg2rad(np.asarray(THUMB_MAX_DEG))
    a, b = params[..., 0], params[..., 1]
    return np.stack([a, b, DIP_PIP_RATIO * b], axis=-1)


def _chain_offsets(angles: np.ndarray, rest: np.ndarray, toward: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """``(..., 3)`` joint angles -> ``(..., 3 points, 3)`` offsets of the next three chain points from the root."""
    cum = np.cumsum(angles, axis=-1)[..., None]  # (..., 3, 1)
    dirs = np.cos(cum) * rest + np.sin(cum) * toward  # (..., 3, 3)
    return np.cumsum(lengths[:, None] * dirs, axis=-2)


def palm_candidates(hand: np.ndarray, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form planar palm pose: ``(rotations (F, 2, 3, 3), scale (F,))``.

    ``rotations[:, c]`` takes hand-frame vectors to camera axes; the two candidates are the planar mirror pair.
    """
    q = np.array([(0.0, 0.0), *[_KNUCKLES[i] for i in _PALM_POINTS[1:]]])
    if mirror:
        q[:, 0] *= -1.0
    q -= q.mean(axis=0)
    x = hand[:, list(_PALM_POINTS)] - hand[:, list(_PALM_POINTS)].mean(axis=1, keepdims=True)  # (F, 5, 2)
    aff = np.einsum("fkd,ke->fde", x, q) @ np.linalg.inv(q.T @ q)  # (F, 2, 2)
    a, b = aff[:, :, 0], aff[:, :, 1]
    aa, bb, ab = np.sum(a * a, -1), np.sum(b * b, -1), np.sum(a * b, -1)
    big = 0.5 * ((aa + bb) + np.sqrt((aa - bb) ** 2 + 4.0 * ab * ab))  # scale², the larger root
    s = np.sqrt(big)
    p = np.sqrt(np.maximum(big - aa, 0.0))
    qd = np.sqrt(np.maximum(big - bb, 0.0)) * np.where(ab > 0.0, -1.0, 1.0)  # p·q = −a·b
    safe = np.maximum(s, 1e-12)[:, None]
    rots = []
    for sign in (1.0, -1.0):
        c0 = np.concatenate([a, sign * p[:, None]], axis=-1) / safe
        c1 = np.concatenate([b, sign * qd[:, None]], axis=-1) / safe
        c0 = _unit(np.where(np.linalg.norm(c0, axis=-1, keepdims=True) > 0, c0, [1.0, 0.0, 0.0]))
        c1 = c1 - np.sum(c1 * c0, -1, keepdims=True) * c0
        c1 = _unit(np.where(np.linalg.norm(c1, axis=-1, keepdims=True) > 1e-9, c1, [0.0, 1.0, 0.0]))
        rots.append(np.stack([c0, c1, np.cross(c0, c1)], axis=-1))  # columns: hand x, y, z in camera axes
    return np.stack(rots, axis=1), s


def _grid(name: str) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """``(lo (2,), hi (2,), steps)`` of a finger's coarse parameter grid (the thumb: one parameter, 21 values)."""
    if name == "thumb":
        return np.array([0.0, 0.0]), np.array([1.0, 0.0]), (21, 1)
    return np.zeros(2), np.deg2rad(np.array(FINGER_MAX_DEG[:2])), FINGER_GRID


def _coarse_errors(name: str, rel: np.ndarray, r2: np.ndarray,
                   model: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Squared errors ``(F, C, G)`` (palm units) of every coarse grid point, for finger points ``rel (F, 3, 2)``
    relative to their root in palm units. The offsets do not depend on the frame: one matrix product projects all."""
    lo, hi, steps = _grid(name)
    g0 = np.stack(np.meshgrid(*[np.linspace(lo[i], hi[i], steps[i]) for i in range(2)], indexing="ij"),
                  axis=-1).reshape(-1, 2)  # (G, 2)
    n_frames, n_cand = r2.shape[:2]
    off0 = _chain_offsets(_joint_angles(name, g0), *model)  # (G, 3, 3)
    proj0 = (r2.reshape(-1, 3) @ off0.reshape(-1, 3).T).reshape(n_frames, n_cand, 2, len(g0), 3)
    diff0 = rel.transpose(0, 2, 1)[:, None, :, None, :] - proj0  # (F, C, 2, G, 3)
    return np.einsum("fcigp,fcigp->fcg", diff0, diff0)


def _local_minima(err: np.ndarray, steps: tuple[int, int], count: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` lowest local minima of each frame's and candidate's error grid ``err (F, C, G)``: their flat
    cells ``(F, C, count)`` and errors (``FORBIDDEN`` where a grid has fewer minima)."""
    n, n_cand = err.shape[:2]
    s0, s1 = steps
    grid = err.reshape(n, n_cand, s0, s1)
    padded = np.pad(grid, ((0, 0), (0, 0), (1, 1), (1, 1)), constant_values=np.inf)
    is_min = np.ones(grid.shape, bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                is_min &= grid <= padded[:, :, 1 + di : 1 + di + s0, 1 + dj : 1 + dj + s1]
    score = np.where(is_min, grid, np.inf).reshape(n, n_cand, -1)
    count = min(count, score.shape[-1])
    cells = np.argsort(score, axis=-1, kind="stable")[..., :count]
    values = np.take_along_axis(score, cells, axis=-1)
    return cells, np.where(np.isfinite(values), values, FORBIDDEN)


def coherent_cells(err: np.ndarray, steps: tuple[int, int], weight: float) -> np.ndarray:
    """The coarse grid cell ``(F, C)`` (flat index) of each frame and palm candidate: among each frame's
    :data:`CURL_MINIMA` lowest local minima of the fit error ``err (F, C, G)``, the path over the take that
    minimises their errors plus ``weight`` per grid step that a parameter moves between frames (L1)."""
    n, n_cand = err.shape[:2]
    cells, values = _local_minima(err, steps, CURL_MINIMA)
    i, j = np.divmod(cells, steps[1])  # (F, C, K)
    # (F - 1, C, K previous, K next): grid steps between a cell of one frame and a cell of the next
    jump = np.abs(i[:-1, :, :, None] - i[1:, :, None, :]) + np.abs(j[:-1, :, :, None] - j[1:, :, None, :])
    out = np.zeros((n, n_cand), np.int64)
    for c in range(n_cand):
        out[:, c] = cells[np.arange(n), c, viterbi(values[:, c], weight * jump[:, c])]
    return out


def _fit_finger(name: str, rel: np.ndarray, r2: np.ndarray, model: tuple[np.ndarray, np.ndarray, np.ndarray],
                start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best parameters ``(F, C, 2)`` and squared errors ``(F, C)`` (palm units) of one finger, both candidates,
    for its points ``rel (F, 3, 2)`` relative to their root in palm units, refined from the coarse grid cells
    ``start (F, C)`` (:func:`coherent_cells`)."""
    rest, toward, lengths = model
    n_frames, n_cand = r2.shape[:2]
    lo, hi, steps = _grid(name)
    rel_t = rel.transpose(0, 2, 1)[:, None, :, None, :]  # (F, 1, 2, 1, 3)

    def errors(params: np.ndarray) -> np.ndarray:  # params (F, C, G, 2) -> (F, C, G)
        off = _chain_offsets(_joint_angles(name, params), rest, toward, lengths)  # (F, C, G, 3, 3)
        g = off.shape[2]
        proj = (r2 @ off.reshape(n_frames, n_cand, g * 3, 3).swapaxes(-1, -2)).reshape(n_frames, n_cand, 2, g, 3)
        diff = rel_t - proj  # (F, C, 2, G, 3) palm units
        return np.einsum("fcigp,fcigp->fcg", diff, diff)

    step = (hi - lo) / np.maximum(np.array(steps) - 1, 1)
    i, j = np.divmod(start, steps[1])
    best = lo + np.stack([i, j], axis=-1) * step  # (F, C, 2)
    err = errors(best[:, :, None, :])[..., 0]
    offsets = np.stack(np.meshgrid(np.linspace(-1, 1, 5), np.linspace(-1, 1, 5), indexing="ij"),
                       axis=-1).reshape(-1, 2)
    for _ in range(REFINEMENTS):
        step = step / 2.0
        cand = np.clip(best[:, :, None, :] + offsets[None, None] * step, lo, hi)  # (F, C, 25, 2)
        err = errors(cand)
        best = np.take_along_axis(cand, np.argmin(err, axis=-1)[..., None, None], axis=2)[:, :, 0]
    return best, np.min(err, axis=-1)


def fit_hand(hand: np.ndarray, *, left: bool, shoulder_width: float,
             curl_step_cost: float = W_CURL_STEP) -> HandFit:
    """Finger curls of one hand.

    Args:
        hand: ``(F, 21, 2)`` hand points, pixels.
        left: True for the left hand (mirrored template).
        shoulder_width: the take's shoulder width in pixels (decides when a hand is too small to be there).
        curl_step_cost: what the path pays per grid step a curl parameter moves between frames (squared palm
            lengths); 0 chooses each frame's best grid cell on its own (``experiments/hand_fit_path.py``).
    """
    if not (np.isfinite(curl_step_cost) and curl_step_cost >= 0):
        raise ValueError(f"curl_step_cost must be a finite number >= 0, got {curl_step_cost}")
    hand = np.asarray(hand, np.float64)
    n = hand.shape[0]
    rots, s = palm_candidates(hand, mirror=left)
    valid = np.isfinite(s) & (s > MIN_PALM_FRACTION * shoulder_width)
    s_safe = np.where(valid, s, 1.0)
    r2 = rots[:, :, :2, :]  # (F, C, 2, 3) projection of hand-frame vectors
    model = _finger_model(left)
    params = {name: np.zeros((n, 2, 2)) for name in _CHAINS}
    errs = np.zeros((n, 2))
    for name, chain in _CHAINS.items():
        rel = (hand[:, list(chain[1:])] - hand[:, chain[0]][:, None, :]) / s_safe[:, None, None]  # palm units
        coarse = np.zeros((n, 2, int(np.prod(_grid(name)[2]))))
        for lo in range(0, n, CHUNK_FRAMES):  # bounded memory: the coarse grid holds ~2·2·289·3 values per frame
            sl = slice(lo, min(lo + CHUNK_FRAMES, n))
            coarse[sl] = _coarse_errors(name, rel[sl], r2[sl], model[name])
        coarse[~valid] = 0.0  # a missing hand: no evidence, the path carries the neighbours' curl through
        cells = coherent_cells(coarse, _grid(name)[2], curl_step_cost)
        for lo in range(0, n, CHUNK_FRAMES):
            sl = slice(lo, min(lo + CHUNK_FRAMES, n))
            params[name][sl], e = _fit_finger(name, rel[sl], r2[sl], model[name], cells[sl])
            errs[sl] += e
    normals = rots[:, :, :, 2]  # (F, C, 3)
    pair = W_PALM_SWITCH * np.linalg.norm(normals[1:, None, :, :] - normals[:-1, :, None, :], axis=-1)
    choice = viterbi(np.where(valid[:, None], errs, 0.0), pair)
    curl = np.zeros((n, 5, 3))
    for k, name in enumerate(FINGERS):
        chosen = params[name][np.arange(n), choice]
        curl[:, k] = _joint_angles(name, chosen)
    normal = normals[np.arange(n), choice]
    error = np.sqrt(errs[np.arange(n), choice] / 15.0)
    if not valid.all():
        curl = interpolate_invalid(curl, valid) if valid.any() else np.zeros_like(curl)
        error = np.where(valid, error, np.nan)
    return HandFit(curl, valid, normal, error)


def curl_limits() -> np.ndarray:
    """``(5, 3)`` maximum curl per finger and joint, radians (thumb row first)."""
    return np.deg2rad(np.array([THUMB_MAX_DEG, *([FINGER_MAX_DEG] * 4)]))


def synthesize_hand(curl: np.ndarray, rotation: np.ndarray, scale: float, wrist: np.ndarray, *,
                    left: bool) -> np.ndarray:
    """Project the hand model: ``(F, 5, 3)`` curls (as the fit parametrises them), ``(F, 3, 3)`` camera-from-hand
    rotations -> ``(F, 21, 2)`` orthographic hand points (tests and figures).

    Only the parameters the model has are honoured: fingers use MCP and PIP (DIP follows PIP), the thumb uses the
    fraction of its CMC limit.
    """
    curl = np.asarray(curl, np.float64)
    n = curl.shape[0]
    sx = -1.0 if left else 1.0
    model = _finger_model(left)
    pts = np.zeros((n, 21, 3))
    for idx, (x, y) in _KNUCKLES.items():
        pts[:, idx] = (sx * x, y, 0.0)
    pts[:, 1] = (sx * _THUMB_CMC[0], _THUMB_CMC[1], _THUMB_CMC[2])
    for k, name in enumerate(FINGERS):
        chain = _CHAINS[name]
        if name == "thumb":
            params = np.stack([curl[:, 0, 0] / np.deg2rad(THUMB_MAX_DEG[0]), np.zeros(n)], axis=-1)
        else:
            params = curl[:, k, :2]
        off = _chain_offsets(_joint_angles(name, params), *model[name])  # (F, 3, 3)
        pts[:, list(chain[1:])] = pts[:, chain[0]][:, None, :] + off
    cam = np.einsum("fij,fkj->fki", np.asarray(rotation, np.float64), pts)
    return scale * cam[..., :2] + np.asarray(wrist, np.float64).reshape(-1, 1, 2)


__all__ = ["FINGERS", "FINGER_MAX_DEG", "HAND_TEMPLATE", "JOINTS", "THUMB_MAX_DEG", "HandFit", "curl_limits",
           "fit_hand", "palm_candidates", "synthesize_hand"]
