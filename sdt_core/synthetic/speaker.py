"""A procedural upper-body speaker (version 2): speech prosody + a hidden style -> OpenPose-137 keypoints at 15 fps.

The body is built around a real mean pose (the reference's hierarchical mean of a speaker, Oliver by default,
converted to global neck-relative pixels). It moves the way people gesture while they talk
(``docs/benchmark_dataset.md`` §4 has the full model):

* the arms make **gesture units** of preparation, strokes timed to prominent syllables, holds while speaking and
  retractions in longer pauses (:mod:`.gestures`), with a vocabulary of stroke forms and hand shapes placed in
  McNeill's gesture space; the rest pose changes now and then, and the speaker shifts posture;
* every limb is a constant-length chain (:mod:`.kinematics`): wrist targets follow minimum-jerk paths, elbows
  come from two-link IK, the hands are a 3-D hand model posed by finger flexion and wrist rotation;
* the head is a rigid 3-D point set that nods on accents and turns and tilts with the strokes;
* lips and jaw open with the loudness of the speech, eyelids blink, shoulders breathe.

Coordinates are 1280x720 image pixels (x right, y down), the neck near (640, 300). Output arrays are
``(N, 3, 137)`` float32: rows x, y, confidence; confidence is 1 for the upper body and ears, 0 for hips, legs and
feet, which are placed below the frame (the 137 -> 121 conversion drops them).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
from scipy import ndimage

from ..data import SPEAKER_STATS
from ..keypoints import (
    FACE_OFFSET,
    FROM_137,
    HEAD_ROOT,
    L_ELBOW,
    L_EYE,
    L_SHOULDER,
    L_WRIST,
    LEFT_HAND_OFFSET,
    LOWER_LIP_INNER,
    NOSE,
    NUM_OPENPOSE_POINTS,
    NUM_POINTS,
    OPENPOSE_NECK,
    R_ELBOW,
    R_EYE,
    R_SHOULDER,
    R_WRIST,
    RIGHT_HAND_OFFSET,
    UPPER_LIP_INNER,
    load_reference_speaker_stats,
    to_global,
)
from .gestures import GesturePlan, plan_gestures
from .kinematics import ViaTrack, head_depths, pose_hand, rotate_2d, rotate_head, two_link_ik
from .prosody import FPS, Prosody, extract_prosody
from .style import FORMS, HANDS, REST_POSES, Style, StyleSegment, check_segments, sample_style

# ---------------------------------------------------------------------------------------------------------------
# The rig: a real mean pose plus constant arm lengths

FOREARM_RATIO: Final = 0.65  # forearm / upper-arm length (2D, both constant), see the docs
PALM_SW: Final = 0.2  # palm length (wrist to middle knuckle, 3-D) in shoulder widths
DEFAULT_ORIGIN: Final = (640.0, 300.0)  # neck position in the image
IMAGE_SIZE: Final = (1280, 720)
FRAME_MARGIN: Final = 4.0  # produced points are kept at least this far inside the image


@dataclass(frozen=True)
class SpeakerRig:
    """Geometry of the procedural speaker.

    Attributes:
        base: ``(121, 2)`` global neck-relative mean pose, pixels.
        upper_arm: ``(right, left)`` shoulder-elbow lengths, pixels (those of the mean pose).
        forearm: ``(right, left)`` elbow-wrist lengths, pixels (``FOREARM_RATIO`` × upper arm).
        origin: image position of the neck, pixels.
        image_size: ``(width, height)`` pixels.
        name: the reference speaker the mean pose comes from.
    """

    base: np.ndarray
    upper_arm: tuple[float, float]
    forearm: tuple[float, float]
    origin: tuple[float, float] = DEFAULT_ORIGIN
    image_size: tuple[int, int] = IMAGE_SIZE
    name: str = ""

    @classmethod
    def from_reference(cls, speaker: str = "oliver", stats_path: str | Path = SPEAKER_STATS, *,
                       forearm_ratio: float = FOREARM_RATIO, origin: tuple[float, float] = DEFAULT_ORIGIN,
                       image_size: tuple[int, int] = IMAGE_SIZE) -> SpeakerRig:
        """The mean pose of ``speaker`` in the reference's hierarchical table, converted to global pixels."""
        stats = load_reference_speaker_stats(stats_path, speaker, hierarchical=True)
        base = to_global(np.asarray(stats.mean, np.float64))
        upper = tuple(float(np.linalg.norm(base[e] - base[s])) for s, e in ((R_SHOULDER, R_ELBOW),
                                                                             (L_SHOULDER, L_ELBOW)))
        fore = (upper[0] * forearm_ratio, upper[1] * forearm_ratio)
        return cls(base, (upper[0], upper[1]), fore, origin, image_size, speaker)

    @property
    def shoulder_width(self) -> float:
        return float(np.linalg.norm(self.base[R_SHOULDER] - self.base[L_SHOULDER]))


@functools.cache
def default_rig() -> SpeakerRig:
    """The rig around Oliver's mean pose (built once; treat its arrays as read-only)."""
    return SpeakerRig.from_reference()


# ---------------------------------------------------------------------------------------------------------------
# Motion constants (shoulder widths, seconds, degrees unless noted)

# Hands are indexed 0 = right (image left, x < 0), 1 = left. SIDE is the outward x direction of each.
SIDE: Final = np.array([-1.0, 1.0])
SHOULDERS: Final = (R_SHOULDER, L_SHOULDER)
ELBOWS: Final = (R_ELBOW, L_ELBOW)
WRISTS: Final = (R_WRIST, L_WRIST)
HAND_OFFSETS: Final = (RIGHT_HAND_OFFSET, LEFT_HAND_OFFSET)

WRIST_DRIFT_SW: Final = 0.012  # smooth idle drift of the wrist targets
DRIFT_SIGMA_S: Final = 1.2
LIP_CLOSED_PX: Final = 1.5
LIP_OPEN_PX: Final = 20.0
LIP_SMOOTH_FRAMES: Final = 0.6
LIP_NOISE_PX: Final = 0.3

ACCENT_THRESHOLD: Final = 0.5  # nuclei at least this prominent nod the head
NOD_DEG: Final = 5.0  # head pitch (chin down) on the most prominent accent
NOD_BOB_SW: Final = 0.012  # and the head's small drop with it
NOD_DELAY_S: Final = 0.03
NOD_SIGMA_S: Final = 0.12
NOD_ROLL_DEG: Final = 2.0
PITCH_LIFT_DEG: Final = 0.5  # chin up per semitone above the median F0 (clipped at ±6 st)
HEAD_NOISE_DEG: Final = (2.0, 1.0, 0.8)  # yaw, pitch, roll idle motion
HEAD_NOISE_SW: Final = 0.004
HEAD_PIVOT_BELOW_NOSE_SW: Final = 0.12  # the head turns about a point this far below the nose tip, behind it

POSTURE_GAP_S: Final = (6.0, 14.0)  # minimum and mean extra time between posture shifts
POSTURE_SHIFT_S: Final = 1.3
POSTURE_ROLL_DEG: Final = 5.0  # torso lean: the shoulder line turns about the neck, uniform within ±
POSTURE_HEAD_SW: Final = (0.03, 0.03)  # head offset from the neck (x, y) at a posture, standard deviation
POSTURE_SHIFT_SW: Final = 0.08  # shoulder girdle offset from the neck (x), standard deviation
POSTURE_YAW_DEG: Final = 5.0

BLINK_RATE_HZ: Final = 0.25
BLINK_MIN_GAP_S: Final = 1.5
BLINK_SIGMA_S: Final = 0.07
BREATH_PX: Final = 1.8
BREATH_PERIOD_S: Final = (3.5, 5.0)
SWAY_PX: Final = (5.0, 2.0)

# Face-70 groups moved by the jaw (weights of the jaw drop).
_LOWER_LIP_W: Final = {55: 0.8, 56: 1.0, 57: 1.0, 58: 1.0, 59: 0.8, 65: 1.0, 66: 1.0, 67: 1.0,
                       48: 0.45, 54: 0.45, 60: 0.45, 64: 0.45}
_EYELIDS: Final = ((37, 41), (38, 40), (43, 47), (44, 46))  # (upper lid, lower lid) face-70 points
_HEAD_POINTS: Final = (NOSE, R_EYE, L_EYE, *range(FACE_OFFSET, FACE_OFFSET + 70))

# OpenPose BODY_25 points that are not part of the 121 layout.
OP_MID_HIP, OP_R_HIP, OP_R_KNEE, OP_R_ANKLE, OP_L_HIP, OP_L_KNEE, OP_L_ANKLE = 8, 9, 10, 11, 12, 13, 14
OP_R_EAR, OP_L_EAR = 17, 18
OP_L_BIG_TOE, OP_L_SMALL_TOE, OP_L_HEEL, OP_R_BIG_TOE, OP_R_SMALL_TOE, OP_R_HEEL = 19, 20, 21, 22, 23, 24
LOWER_BODY_137: Final = (8, 9, 10, 11, 12, 13, 14, 19, 20, 21, 22, 23, 24)


def _jaw_weights() -> np.ndarray:
    """``(121,)`` jaw-drop weight of each point (0 outside the lower lip and jaw)."""
    w = np.zeros(NUM_POINTS)
    for j in range(17):
        w[FACE_OFFSET + j] = 0.9 * max(0.0, 1.0 - abs(j - 8) / 8.0) ** 1.2
    for f, v in _LOWER_LIP_W.items():
        w[FACE_OFFSET + f] = v
    return w


# ---------------------------------------------------------------------------------------------------------------
# Signal helpers


def smooth_noise(rng: np.random.Generator, n: int, sigma_frames: float, dims: int = 1) -> np.ndarray:
    """``(n, dims)`` Gaussian-smoothed white noise with unit standard deviation (exactly, in expectation)."""
    radius = max(1, int(np.ceil(4.0 * sigma_frames)))
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma_frames) ** 2)
    k /= np.sqrt(np.sum(k * k))
    white = rng.standard_normal((n + 2 * radius, dims))
    return ndimage.correlate1d(white, k, axis=0, mode="constant")[radius : radius + n]


def _crossfade(values: np.ndarray, starts: np.ndarray, n: int, width: float) -> np.ndarray:
    """Per-frame parameters ``(n, P)`` from per-segment ``values (S, P)``: raised-cosine ramps of ``width``
    frames centred on each segment start (after the first)."""
    f = np.arange(n, dtype=np.float64)
    out = np.repeat(values[:1].astype(np.float64), n, axis=0)
    for s in range(1, len(values)):
        x = np.clip((f - (starts[s] - 0.5 * width)) / max(width, 1e-9), 0.0, 1.0)
        ramp = 0.5 - 0.5 * np.cos(np.pi * x)
        out += ramp[:, None] * (values[s] - values[s - 1])[None, :]
    return out


def nod_kernel(u: np.ndarray) -> np.ndarray:
    """Head nod ``u`` seconds after an accent: a Gaussian bump peaking 30 ms after it."""
    return np.exp(-0.5 * ((u - NOD_DELAY_S) / NOD_SIGMA_S) ** 2)


def _accumulate(times: np.ndarray, weights: np.ndarray, kernel: Callable[[np.ndarray], np.ndarray], n: int, fps: int,
                span_s: float) -> np.ndarray:
    """``(n, D)``: sum over events k of ``weights[k] (D,)`` · ``kernel(t_f - times[k])`` at frame centres ``t_f``."""
    out = np.zeros((n, weights.shape[1]))
    if len(times) == 0 or n == 0:
        return out
    centre = np.floor(times * fps).astype(np.int64)
    reach = int(np.ceil(span_s * fps)) + 1
    for off in range(-reach, reach + 1):
        f = centre + off
        ok = (f >= 0) & (f < n)
        u = (f[ok] + 0.5) / fps - times[ok]
        np.add.at(out, f[ok], weights[ok] * kernel(u)[:, None])
    return out


def _posture_track(rng: np.random.Generator, duration: float, pause_starts: np.ndarray) -> ViaTrack:
    """Posture shifts: torso roll (degrees), head offset (x, y in shoulder widths), head yaw bias (degrees) and
    the shoulder girdle's sideways offset from the neck (shoulder widths), each held for a while and changed over
    :data:`POSTURE_SHIFT_S` s, preferably at the start of a pause."""

    def draw() -> np.ndarray:
        return np.array([rng.uniform(-POSTURE_ROLL_DEG, POSTURE_ROLL_DEG), rng.normal(0.0, POSTURE_HEAD_SW[0]),
                         rng.normal(0.0, POSTURE_HEAD_SW[1]), rng.normal(0.0, POSTURE_YAW_DEG),
                         rng.normal(0.0, POSTURE_SHIFT_SW)])

    track = ViaTrack(draw())
    t = 0.0
    while True:
        t += POSTURE_GAP_S[0] + rng.exponential(POSTURE_GAP_S[1])
        value = draw()
        if t >= duration:
            return track
        near = pause_starts[np.abs(pause_starts - t) < 2.0]
        start = float(near[0]) if len(near) else t
        if start > track.last_time:
            track.move(start, start + POSTURE_SHIFT_S, value)
            t = start + POSTURE_SHIFT_S


def _blink_closure(rng: np.random.Generator, n: int, fps: int) -> np.ndarray:
    """``(n,)`` eyelid closure in [0, 1]: blinks at 1.5 s plus exponential gaps (mean 4 s)."""
    duration = n / fps
    gaps = rng.exponential(1.0 / BLINK_RATE_HZ, int(np.ceil(duration * BLINK_RATE_HZ * 2)) + 2) + BLINK_MIN_GAP_S
    times = np.cumsum(gaps) - rng.uniform(0.0, 1.0 / BLINK_RATE_HZ)
    times = times[(times > -1.0) & (times < duration + 1.0)]
    closure = _accumulate(times, np.ones((len(times), 1)), lambda u: np.exp(-0.5 * (u / BLINK_SIGMA_S) ** 2),
                          n, fps, 0.3)[:, 0]
    return np.clip(closure, 0.0, 1.0)


# ---------------------------------------------------------------------------------------------------------------
# The generator


@dataclass(frozen=True)
class HeadMotion:
    """Gains of the head's three rotations (1 = the benchmark speaker; the style's head tilt is always kept).

    ``HeadMotion(yaw=0.0, pitch=0.0)`` keeps the head turning in the image plane only, as the version-1 speaker
    did: a clean signal for testing an in-plane head estimator.
    """

    yaw: float = 1.0
    pitch: float = 1.0
    roll: float = 1.0


@dataclass(frozen=True)
class _Noise:
    """Every smooth noise and periodic draw of a take, drawn in one fixed order."""

    drift: np.ndarray  # (n, 2, 2) shoulder widths
    head: np.ndarray  # (n, 3) unit smooth noise: yaw, pitch, roll
    head_shift: np.ndarray  # (n, 2) unit smooth noise
    lip: np.ndarray  # (n,) px
    sway: np.ndarray  # (n, 2) px
    breath_period: float
    breath_phase: float
    roll_sign: np.ndarray  # (K,) ±1 per syllable nucleus


def _draw_noise(rng: np.random.Generator, n: int, fps: int, k: int) -> _Noise:
    return _Noise(drift=smooth_noise(rng, n, DRIFT_SIGMA_S * fps, 4).reshape(n, 2, 2) * WRIST_DRIFT_SW,
                  head=smooth_noise(rng, n, 1.3 * fps, 3), head_shift=smooth_noise(rng, n, 1.5 * fps, 2),
                  lip=smooth_noise(rng, n, 2.0, 1)[:, 0] * LIP_NOISE_PX,
                  sway=smooth_noise(rng, n, 2.0 * fps, 2) * np.asarray(SWAY_PX),
                  breath_period=float(rng.uniform(*BREATH_PERIOD_S)),
                  breath_phase=float(rng.uniform(0.0, 2.0 * np.pi)),
                  roll_sign=np.where(rng.random(k) < 0.5, -1.0, 1.0))


def _arms(pts: np.ndarray, plan: GesturePlan, noise: _Noise, torso_roll: np.ndarray, torso_shift: np.ndarray,
          rig: SpeakerRig, t: np.ndarray) -> None:
    """Shoulders (leaning and breathing), elbows and wrists from IK, hands posed; writes into ``pts``."""
    sw = rig.shoulder_width
    for h in range(2):
        values = plan.tracks[h].sample(t)  # (n, 14): u, v, hand shape
        uv = values[:, :2] + plan.overlay[:, h] + noise.drift[:, h]
        target = rotate_2d(np.stack([SIDE[h] * uv[:, 0], uv[:, 1]], axis=-1) * sw, torso_roll) + torso_shift
        shoulder = pts[:, SHOULDERS[h]]
        elbow, wrist = two_link_ik(shoulder, target, rig.upper_arm[h], rig.forearm[h], SIDE[h])
        pts[:, ELBOWS[h]] = elbow
        pts[:, WRISTS[h]] = wrist
        fore = wrist - elbow
        off = HAND_OFFSETS[h]
        pts[:, off : off + 21] = pose_hand(values[:, 2:], np.arctan2(fore[:, 1], fore[:, 0]), wrist, PALM_SW * sw,
                                           SIDE[h])


def _face(pts: np.ndarray, prosody: Prosody, segments: Sequence[StyleSegment], plan: GesturePlan, noise: _Noise,
          posture: np.ndarray, closure: np.ndarray, rig: SpeakerRig, t: np.ndarray, transition_frames: float,
          gains: HeadMotion) -> np.ndarray:
    """Jaw and lips, blinks, then the rigid 3-D head motion; returns the ears ``(n, 2, 2)``."""
    n, fps = prosody.num_frames, prosody.fps
    base, sw = rig.base, rig.shoulder_width
    speaking = 1.0 - prosody.pause.astype(np.float64)
    d0 = float(np.linalg.norm(base[LOWER_LIP_INNER] - base[UPPER_LIP_INNER]))
    drive = ndimage.gaussian_filter1d(prosody.loudness * speaking, LIP_SMOOTH_FRAMES, mode="nearest")
    opening = np.maximum(LIP_CLOSED_PX + (LIP_OPEN_PX - LIP_CLOSED_PX) * np.clip(drive, 0.0, 1.0) + noise.lip, 0.8)
    pts[:, :, 1] += (opening - d0)[:, None] * _jaw_weights()[None, :]
    for up, low in _EYELIDS:
        a, b = FACE_OFFSET + up, FACE_OFFSET + low
        pts[:, a] += 0.85 * closure[:, None] * (pts[:, b] - pts[:, a])

    ears0 = np.stack([base[FACE_OFFSET + 0] + np.array([-6.0, -4.0]), base[FACE_OFFSET + 16] + np.array([6.0, -4.0])])
    head_idx = list(_HEAD_POINTS)
    nose_tip = base[HEAD_ROOT]
    half_width = 0.5 * float(np.linalg.norm(base[FACE_OFFSET + 16] - base[FACE_OFFSET + 0]))
    depth = np.concatenate([head_depths(base[head_idx], nose_tip, half_width), [0.0, 0.0]])
    pivot = nose_tip + np.array([0.0, HEAD_PIVOT_BELOW_NOSE_SW * sw])

    prom, times = prosody.nuclei_prominence, prosody.nuclei_s
    accent = prom >= ACCENT_THRESHOLD
    nods = _accumulate(times[accent], np.stack([prom[accent], prom[accent] * noise.roll_sign[accent]], axis=1),
                       nod_kernel, n, fps, 0.5)
    pitch_st = ndimage.gaussian_filter1d(np.clip(prosody.pitch_st, -6.0, 6.0), 3.0, mode="nearest")
    tilt = _crossfade(np.array([[s.style.head_tilt] for s in segments]), np.array([s.start_frame for s in segments]),
                      n, transition_frames)[:, 0]
    cue = plan.head.sample(t)  # (n, 3) degrees: gesture-tied yaw, pitch, roll
    yaw = gains.yaw * (cue[:, 0] + posture[:, 3] + HEAD_NOISE_DEG[0] * noise.head[:, 0])
    pitch = gains.pitch * (cue[:, 1] + NOD_DEG * nods[:, 0] - PITCH_LIFT_DEG * pitch_st
                           + HEAD_NOISE_DEG[1] * noise.head[:, 1])
    roll = tilt + gains.roll * (cue[:, 2] + NOD_ROLL_DEG * nods[:, 1] + HEAD_NOISE_DEG[2] * noise.head[:, 2])
    head0 = np.concatenate([pts[:, head_idx], np.repeat(ears0[None], n, axis=0)], axis=1)  # (n, k, 2)
    # The face shape varies per frame (lips, lids), so rotate the per-frame offsets from the mean face.
    rest = np.concatenate([base[head_idx], ears0])
    rotated_rest = rotate_head(rest, depth, pivot, *np.deg2rad([yaw, pitch, roll]))  # (n, k, 2)
    # The lip and lid offsets turn with the head's in-plane roll (small yaw/pitch leave them as they are).
    moved = rotated_rest + rotate_2d(head0 - rest[None], np.deg2rad(roll))
    shift = np.stack([posture[:, 1] * sw + HEAD_NOISE_SW * sw * noise.head_shift[:, 0],
                      posture[:, 2] * sw + NOD_BOB_SW * sw * nods[:, 0] + HEAD_NOISE_SW * sw * noise.head_shift[:, 1]],
                     axis=1)
    moved += shift[:, None, :]
    pts[:, head_idx] = moved[:, : len(head_idx)]
    return moved[:, len(head_idx) :]


def synthesize_pose(prosody: Prosody, segments: Sequence[StyleSegment], seed: int | np.random.SeedSequence, *,
                    rig: SpeakerRig | None = None, transition_frames: float = 20.0,
                    head: HeadMotion = HeadMotion()) -> np.ndarray:
    """OpenPose-137 keypoints ``(N, 3, 137)`` float32 (x, y, confidence) for ``prosody``'s N frames.

    ``segments`` must tile ``[0, N)``; the continuous head tilt cross-fades over ``transition_frames`` frames
    centred on each segment boundary, the other style factors act through the gesture plan. ``head`` scales the
    head's rotations. The same prosody, segments, seed, rig and gains give identical arrays.
    """
    rig = rig or default_rig()
    n, fps = prosody.num_frames, prosody.fps
    check_segments(segments, n)
    rng = np.random.default_rng(seed)
    t = (np.arange(n) + 0.5) / fps

    # Random draws, always in this order: the gesture plan, the noises, the posture shifts, the blinks.
    plan = plan_gestures(prosody, segments, rng)
    noise = _draw_noise(rng, n, fps, len(prosody.nuclei_s))
    pause_edges = np.flatnonzero(np.diff(np.concatenate([[0], prosody.pause.astype(np.int8)])) == 1) / fps
    posture = _posture_track(rng, n / fps, pause_edges).sample(t)  # (n, 5)
    closure = _blink_closure(rng, n, fps)

    # Torso: the shoulder line leans about the neck and breathes.
    torso_roll = np.deg2rad(posture[:, 0])
    torso_shift = np.stack([posture[:, 4] * rig.shoulder_width, np.zeros(n)], axis=1)
    pts = np.repeat(rig.base[None], n, axis=0)  # (n, 121, 2) neck-relative
    breath = BREATH_PX * (0.5 - 0.5 * np.cos(2.0 * np.pi * t / noise.breath_period + noise.breath_phase))
    for s in SHOULDERS:
        pts[:, s] = rotate_2d(pts[:, s], torso_roll) + torso_shift
        pts[:, s, 1] -= breath
    _arms(pts, plan, noise, torso_roll, torso_shift, rig, t)
    ears = _face(pts, prosody, segments, plan, noise, posture, closure, rig, t, transition_frames, head)
    return _to_openpose(pts, ears, noise.sway, rig)


def _to_openpose(pts: np.ndarray, ears: np.ndarray, sway: np.ndarray, rig: SpeakerRig) -> np.ndarray:
    """Neck-relative 121 points + ears -> ``(n, 3, 137)`` image pixels with confidences."""
    n = pts.shape[0]
    sw = rig.shoulder_width
    neck = np.asarray(rig.origin)[None, :] + sway  # (n, 2)
    xy = np.zeros((n, NUM_OPENPOSE_POINTS, 2))
    conf = np.zeros((n, NUM_OPENPOSE_POINTS))
    xy[:, list(FROM_137)] = neck[:, None, :] + pts
    xy[:, OPENPOSE_NECK] = neck
    xy[:, [OP_R_EAR, OP_L_EAR]] = neck[:, None, :] + ears
    conf[:, list(FROM_137)] = 1.0
    conf[:, [OPENPOSE_NECK, OP_R_EAR, OP_L_EAR]] = 1.0
    width, height = rig.image_size
    xy[..., 0] = np.clip(xy[..., 0], FRAME_MARGIN, width - FRAME_MARGIN)
    xy[..., 1] = np.clip(xy[..., 1], FRAME_MARGIN, height - FRAME_MARGIN)

    # Hips, legs and feet: plausible places below the frame, not detected.
    lower = {OP_MID_HIP: (0.0, 1.55), OP_R_HIP: (-0.3, 1.55), OP_L_HIP: (0.3, 1.55),
             OP_R_KNEE: (-0.32, 2.8), OP_L_KNEE: (0.32, 2.8), OP_R_ANKLE: (-0.33, 4.0), OP_L_ANKLE: (0.33, 4.0),
             OP_R_BIG_TOE: (-0.25, 4.15), OP_R_SMALL_TOE: (-0.38, 4.12), OP_R_HEEL: (-0.34, 4.06),
             OP_L_BIG_TOE: (0.25, 4.15), OP_L_SMALL_TOE: (0.38, 4.12), OP_L_HEEL: (0.34, 4.06)}
    for idx, (dx, dy) in lower.items():
        xy[:, idx] = neck + np.array([dx * sw, dy * sw])
    return np.concatenate([xy.transpose(0, 2, 1), conf[:, None, :]], axis=1).astype(np.float32)


@dataclass(frozen=True)
class SyntheticTake:
    """Keypoints ``pose (N, 3, 137)`` float32, the style ``segments`` and the ``prosody`` they came from."""

    pose: np.ndarray
    segments: tuple[StyleSegment, ...]
    prosody: Prosody


def synthesize_speaker(audio: np.ndarray, seed: int | np.random.SeedSequence, *,
                       segments: Sequence[StyleSegment] | Style | None = None, rig: SpeakerRig | None = None,
                       transition_frames: float = 20.0, head: HeadMotion = HeadMotion()) -> SyntheticTake:
    """Keypoints for 16 kHz mono ``audio``: one sampled style (from ``seed``) unless a style or segments are given.

    A single :class:`Style` covers the whole take; ``segments`` must tile its ``N = len(audio)·15 // 16000``
    frames.
    """
    prosody = extract_prosody(np.asarray(audio))
    n = prosody.num_frames
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    style_seq, motion_seq = ss.spawn(2)
    if segments is None:
        segments = (StyleSegment(0, n, sample_style(np.random.default_rng(style_seq))),)
    elif isinstance(segments, Style):
        segments = (StyleSegment(0, n, segments),)
    segments = tuple(segments)
    pose = synthesize_pose(prosody, segments, motion_seq, rig=rig, transition_frames=transition_frames, head=head)
    return SyntheticTake(pose, segments, prosody)


__all__ = [
    "FORMS",
    "FPS",
    "HANDS",
    "REST_POSES",
    "HeadMotion",
    "SpeakerRig",
    "Style",
    "StyleSegment",
    "SyntheticTake",
    "check_segments",
    "default_rig",
    "nod_kernel",
    "sample_style",
    "smooth_noise",
    "synthesize_pose",
    "synthesize_speaker",
    "two_link_ik",
]
