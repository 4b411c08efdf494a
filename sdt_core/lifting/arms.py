"""Arms: 3-D elbow and wrist targets with the rig's exact segment lengths, from 2-D keypoints on the rig plane.

For a segment whose 2-D (scaled) vector is ``v`` and whose rig length is ``L``, the out-of-plane depth is
``h = sqrt(L² − |v|²)``; where ``|v| > L`` the 2-D vector is shortened to ``L`` and ``h = 0`` (a *clamped* frame).
Each segment then has two mirror solutions, ``±h`` toward the camera. The signs of the upper arm and forearm of a
side (four combinations per frame) are chosen for the whole take at once by a Viterbi pass (:mod:`.dp`):

* unary costs: the wrist behind the shoulder plane (strong), the elbow behind it (weak), an elbow bent beyond
  :data:`MAX_FLEXION_DEG` (strong);
* transition costs: a change of state costs the jump of elbow and wrist depth it causes (staying costs nothing);
  a segment's sign may only change between two frames if its depth is at most :data:`FLIP_DEPTH` × its length in
  one of them, i.e. where the 2-D length passes (near) the full length. Elsewhere the sign is constant, so the arm
  never pops through the image plane.

Positions: the shoulders follow their keypoints, shifted by one constant per side (the *anchor*) that puts the
take's mean shoulder on the rig's shoulder joint (``Y`` is the rig's). Smoothing and ``strength`` both preserve the
mean, so on average the shoulders sit exactly on the rig's joints whatever those settings are. The elbow and wrist
hang from the shoulder by the lifted segments. Forward (toward the camera) is −Y. Two modes for the 2-D segment
vectors:

* ``"positions"`` (default): the shoulder-width-scaled vectors as they are. Wherever no segment is clamped, the
  2-D projection (X, Z) of every arm target equals the scaled keypoint plus that side's anchor: the silhouette of
  the take, hands where the take has them. A rig whose arms are long for its shoulder width (relative to the
  speaker) gets arms tilted toward the camera in every frame; short arms get clamped frames.
* ``"proportional"``: each segment vector is rescaled by ``rig length / speaker length`` (:func:`speaker_arms`).
  This keeps the speaker's foreshortening *ratios* (segment angles) instead of the hand positions, so the pose
  reads the same on any rig: upper arms that hang in the take hang on the rig, forearms that point at the camera
  point forward.
* ``"auto"`` (the default): ``"proportional"`` wherever the rig's segment lengths differ from the speaker's by more
  than :data:`PROPORTION_TOLERANCE` (relative to the shoulder width), else ``"positions"``.

The speaker's 3-D segment lengths are estimated from the take (:func:`speaker_arms`): the upper arm's from the
:data:`SPEAKER_LENGTH_PERCENTILE` th percentile of its scaled 2-D length, taken as an arm hanging
:data:`UPPER_ARM_PITCH_DEG` forward of the image plane (a standing speaker's upper arms hang slightly forward, and
the longest 2-D upper arm is such a hanging one); a forearm that gestures in front of the body is seldom seen at
full length, so its length is at least :data:`FOREARM_TO_UPPER_ARM` times the upper arm's (adult proportions).
That is what puts hands that the take holds low and in front of the torso 10-30 cm in front of the rig's chest
(docs/lifting.md §3.2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from ..errors import KeypointError
from ..keypoints import L_ELBOW, L_SHOULDER, L_WRIST, R_ELBOW, R_SHOULDER, R_WRIST
from .rig import RigMeasurements
from .viterbi import FORBIDDEN, viterbi

SIDES: Final = ("right", "left")  # side index 0, 1 everywhere in lifting
ARM_POINTS: Final = ((R_SHOULDER, R_ELBOW, R_WRIST), (L_SHOULDER, L_ELBOW, L_WRIST))
OUTWARD: Final = (-1.0, 1.0)  # +X is the character's left

W_WRIST_BEHIND: Final = 4.0  # per frame, per arm length of wrist depth behind the shoulder plane
W_ELBOW_BEHIND: Final = 1.0
W_FLEXION: Final = 10.0  # per unit of cosine beyond the flexion limit
MAX_FLEXION_DEG: Final = 150.0  # elbow flexion limit (anatomical range about 0-150°)
W_CONTINUITY: Final = 20.0  # per arm length of the elbow + wrist depth jump that a change of state causes
FLIP_DEPTH: Final = 0.25  # a sign may change only where depth <= this × segment length (within ~14.5° of the plane)

# Pole direction used when the arm is (nearly) straight: behind, outward and down from the elbow.
POLE_DEFAULT: Final = (0.5, 1.0, -0.5)  # (outward, behind (+Y), Z)
POLE_BEND_RANGE: Final = (0.03, 0.15)  # elbow offset from the shoulder-wrist line, in upper-arm lengths
ARM_MODES: Final = ("auto", "positions", "proportional")
SPEAKER_LENGTH_PERCENTILE: Final = 98.0
# Adult forearm (elbow-wrist) over upper arm (shoulder-elbow joint centres): about 25-26 cm over 30-33 cm.
FOREARM_TO_UPPER_ARM: Final = 0.82
UPPER_ARM_PITCH_DEG: Final = 10.0  # the longest 2-D upper arm: one hanging this far forward of the image plane
PROPORTION_TOLERANCE: Final = 0.10  # "auto" keeps the take's positions only for rigs this close to the speaker

# Sign states: (upper arm, forearm), +1 = toward the camera (−Y).
_S1: Final = np.array([1.0, 1.0, -1.0, -1.0])
_S2: Final = np.array([1.0, -1.0, 1.0, -1.0])


@dataclass(frozen=True)
class ArmLift:
    """Per-frame arm targets, side index 0 = right, 1 = left, rig space.

    Attributes:
        shoulder, elbow, wrist: ``(F, 2, 3)`` positions.
        pole: ``(F, 2, 3)`` IK pole targets: ``elbow + upper_arm_length × unit direction the elbow points``.
        sign: ``(F, 2, 2)`` int8 depth signs of (upper arm, forearm): +1 toward the camera (−Y), −1 away.
        depth: ``(F, 2, 2)`` unsigned out-of-plane depths ``h`` of (upper arm, forearm), rig units.
        clamped: ``(F, 2, 2)`` bool: the 2-D segment was longer than the rig's and was shortened.
        anchor: ``(2, 2)`` per-side (X, Z) shift applied to the scaled keypoints.
        mode: the arm mode used (``"positions"`` or ``"proportional"``; ``"auto"`` resolved).
        speaker: the speaker's estimated segment lengths.
    """

    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    pole: np.ndarray
    sign: np.ndarray
    depth: np.ndarray
    clamped: np.ndarray
    anchor: np.ndarray
    mode: str = "positions"
    speaker: SpeakerArms | None = None


def segment_depth(v: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lift 2-D segment vectors ``v (F, 2)`` to length ``length``: ``(v' (F, 2), h (F,), clamped (F,) bool)``.

    ``|v'|² + h² = length²`` to rounding; ``v' = v`` unless ``|v| > length``, where ``v'`` is ``v`` shortened.
    """
    n = np.linalg.norm(v, axis=-1)
    clamped = n > length
    v = np.where(clamped[:, None], v * (length / np.where(clamped, n, 1.0))[:, None], v)
    h = np.sqrt(np.maximum(length * length - np.sum(v * v, axis=-1), 0.0))
    return v, np.where(clamped, 0.0, h), clamped


def choose_signs(v1: np.ndarray, h1: np.ndarray, v2: np.ndarray, h2: np.ndarray, l1: float,
                 l2: float) -> np.ndarray:
    """The Viterbi choice of ``(F, 2)`` signs (upper arm, forearm) for one side; see the module docstring."""
    total = l1 + l2
    de = _S1[None] * h1[:, None]  # (F, 4) elbow depth toward the camera
    dw = de + _S2[None] * h2[:, None]  # (F, 4) wrist depth
    cos_flex = (np.sum(v1 * v2, axis=-1)[:, None] + _S1 * _S2 * (h1 * h2)[:, None]) / (l1 * l2)
    cos_lim = np.cos(np.deg2rad(MAX_FLEXION_DEG))
    unary = (W_WRIST_BEHIND * np.maximum(-dw, 0.0) / total + W_ELBOW_BEHIND * np.maximum(-de, 0.0) / total
             + W_FLEXION * np.maximum(cos_lim - cos_flex, 0.0))
    # Switching state costs the depth jump it causes; staying costs nothing (penalising all depth motion would
    # favour sign pairs whose depth changes cancel, a bias with no anatomical reason).
    pair = W_CONTINUITY * (np.abs(de[1:, None, :] - de[:-1, :, None])
                           + np.abs(dw[1:, None, :] - dw[:-1, :, None])) / total  # (F-1, 4 prev, 4 next)
    pair[:, np.arange(4), np.arange(4)] = 0.0
    can1 = np.minimum(h1[1:], h1[:-1]) <= FLIP_DEPTH * l1
    can2 = np.minimum(h2[1:], h2[:-1]) <= FLIP_DEPTH * l2
    change1 = _S1[:, None] != _S1[None, :]
    change2 = _S2[:, None] != _S2[None, :]
    blocked = (change1[None] & ~can1[:, None, None]) | (change2[None] & ~can2[:, None, None])
    pair = np.where(blocked, FORBIDDEN, pair)
    path = viterbi(unary, pair)
    return np.stack([_S1[path], _S2[path]], axis=-1)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def pole_targets(shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray, upper: float, side: int) -> np.ndarray:
    """IK pole targets ``(F, 3)`` for one side.

    The direction is the elbow's offset from the shoulder-wrist line (the arm's bend), blended into
    :data:`POLE_DEFAULT` (made perpendicular to the arm) as the arm straightens, so it stays defined and continuous
    when the arm is straight. The target sits one upper-arm length from the elbow along that direction.
    """
    axis = wrist - shoulder
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    m = elbow - shoulder
    perp = m - np.sum(m * axis, axis=-1, keepdims=True) * axis
    bend = np.linalg.norm(perp, axis=-1)
    perp_hat = perp / np.maximum(bend, 1e-12)[:, None]
    g = np.array([OUTWARD[side] * POLE_DEFAULT[0], POLE_DEFAULT[1], POLE_DEFAULT[2]])
    g_perp = g[None] - np.sum(g[None] * axis, axis=-1, keepdims=True) * axis
    g_norm = np.linalg.norm(g_perp, axis=-1, keepdims=True)
    down = np.array([0.0, 0.0, -1.0])[None] - axis[:, 2:3] * axis  # second fallback: the arm points along g
    g_perp = np.where(g_norm > 1e-3, g_perp / np.maximum(g_norm, 1e-12),
                      down / np.maximum(np.linalg.norm(down, axis=-1, keepdims=True), 1e-12))
    lo, hi = POLE_BEND_RANGE
    w = _smoothstep((bend / upper - lo) / (hi - lo))[:, None]
    d = w * perp_hat + (1.0 - w) * g_perp
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    d = np.where(n > 0.1, d / np.maximum(n, 1e-12), np.where(w >= 0.5, perp_hat, g_perp))
    return elbow + upper * d


@dataclass(frozen=True)
class SpeakerArms:
    """The speaker's estimated 3-D segment lengths per side, in the units of the plane (rig units).

    Attributes:
        upper, fore: ``(2,)`` upper-arm and forearm lengths (right, left).
    """

    upper: np.ndarray
    fore: np.ndarray


def speaker_arms(plane: np.ndarray) -> SpeakerArms:
    """The speaker's segment lengths from a take on the rig plane ``(F, 121, 2)`` (module docstring)."""
    upper, fore = np.zeros(2), np.zeros(2)
    for side, (si, ei, wi) in enumerate(ARM_POINTS):
        seen = np.percentile(np.linalg.norm(plane[:, ei] - plane[:, si], axis=-1), SPEAKER_LENGTH_PERCENTILE)
        upper[side] = seen / np.cos(np.radians(UPPER_ARM_PITCH_DEG))
        seen = np.percentile(np.linalg.norm(plane[:, wi] - plane[:, ei], axis=-1), SPEAKER_LENGTH_PERCENTILE)
        fore[side] = max(seen, FOREARM_TO_UPPER_ARM * upper[side])
    return SpeakerArms(upper, fore)


def choose_mode(mode: str, speaker: SpeakerArms, rig: RigMeasurements) -> str:
    """``"positions"`` or ``"proportional"``: ``mode`` itself, or for ``"auto"`` what the proportions call for."""
    if mode not in ARM_MODES:
        raise KeypointError(f"arm mode must be one of {ARM_MODES}, got {mode!r}")
    if mode != "auto":
        return mode
    rig_lengths = np.concatenate([rig.upper_arms, rig.forearms])
    ratio = rig_lengths / np.maximum(np.concatenate([speaker.upper, speaker.fore]), 1e-12 * rig.shoulder_width)
    return "proportional" if np.max(np.abs(ratio - 1.0)) > PROPORTION_TOLERANCE else "positions"


def _scaled(seg: np.ndarray, rig_length: float, speaker_length: float) -> np.ndarray:
    """Segment vectors ``(F, 2)`` rescaled so the speaker's length becomes the rig's."""
    return seg * (rig_length / max(speaker_length, 1e-12 * rig_length))


def lift_arms(plane: np.ndarray, rig: RigMeasurements, *, mode: str = "auto",
              speaker: SpeakerArms | None = None) -> ArmLift:
    """Lift both arms.

    Args:
        plane: ``(F, 121, 2)`` keypoints mapped onto the rig's X-Z plane (:meth:`.scale.PlaneMap.to_plane`).
        rig: the rig's measurements.
        mode: ``"auto"``, ``"positions"`` or ``"proportional"`` (module docstring).
        speaker: the speaker's segment lengths; default :func:`speaker_arms` of ``plane`` (pass the unscaled
            take's, so that ``strength`` does not change them).

    Returns:
        An :class:`ArmLift`; ``mode`` holds the mode used.
    """
    plane = np.asarray(plane, np.float64)
    speaker = speaker_arms(plane) if speaker is None else speaker
    mode = choose_mode(mode, speaker, rig)
    n = plane.shape[0]
    out = {k: np.zeros((n, 2, 3)) for k in ("shoulder", "elbow", "wrist", "pole")}
    sign = np.zeros((n, 2, 2), np.int8)
    depth = np.zeros((n, 2, 2))
    clamped = np.zeros((n, 2, 2), bool)
    anchor = np.zeros((2, 2))
    rig_sh = rig.shoulders
    for side, (si, ei, wi) in enumerate(ARM_POINTS):
        l1, l2 = float(rig.upper_arms[side]), float(rig.forearms[side])
        anchor[side] = rig_sh[side, [0, 2]] - plane[:, si].mean(axis=0)
        s2d = plane[:, si] + anchor[side]
        e2d = plane[:, ei] + anchor[side]
        w2d = plane[:, wi] + anchor[side]
        if mode == "proportional":
            v1, h1, c1 = segment_depth(_scaled(e2d - s2d, l1, speaker.upper[side]), l1)
            v2, h2, c2 = segment_depth(_scaled(w2d - e2d, l2, speaker.fore[side]), l2)
        else:
            v1, h1, c1 = segment_depth(e2d - s2d, l1)
            v2, h2, c2 = segment_depth(w2d - (s2d + v1), l2)  # forearm from the (possibly shortened) elbow
        signs = choose_signs(v1, h1, v2, h2, l1, l2)
        sh = np.stack([s2d[:, 0], np.full(n, rig_sh[side, 1]), s2d[:, 1]], axis=-1)
        el = sh + np.stack([v1[:, 0], -signs[:, 0] * h1, v1[:, 1]], axis=-1)
        wr = el + np.stack([v2[:, 0], -signs[:, 1] * h2, v2[:, 1]], axis=-1)
        out["shoulder"][:, side], out["elbow"][:, side], out["wrist"][:, side] = sh, el, wr
        out["pole"][:, side] = pole_targets(sh, el, wr, l1, side)
        sign[:, side] = signs.astype(np.int8)
        depth[:, side, 0], depth[:, side, 1] = h1, h2
        clamped[:, side, 0], clamped[:, side, 1] = c1, c2
    return ArmLift(out["shoulder"], out["elbow"], out["wrist"], out["pole"], sign, depth, clamped, anchor, mode,
                   speaker)


__all__ = ["ARM_MODES", "ARM_POINTS", "FLIP_DEPTH", "FOREARM_TO_UPPER_ARM", "MAX_FLEXION_DEG", "PROPORTION_TOLERANCE",
           "SIDES", "UPPER_ARM_PITCH_DEG", "ArmLift", "SpeakerArms", "choose_mode", "choose_signs", "lift_arms",
           "pole_targets", "segment_depth", "speaker_arms"]
