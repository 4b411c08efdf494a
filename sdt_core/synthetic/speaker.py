"""A procedural upper-body speaker: speech prosody + a hidden style -> OpenPose-137 keypoints at 15 fps.

The body is built around a real mean pose (the reference's hierarchical mean of a speaker, Oliver by default,
converted to global neck-relative pixels). Per frame it moves by a deterministic function of the speech
(:class:`~sdt_core.synthetic.prosody.Prosody`), of a per-segment :class:`Style` that the audio does not determine,
and of smooth noise drawn from a seed. The full model is written out in ``docs/benchmark_dataset.md``; in short:

* lips and jaw open by ``1.5 + 18.5·m(t)`` px (inner-lip gap, 121 points 71-75), ``m`` the lightly smoothed
  loudness, zero in pauses;
* the face (all 70 points, nose, eyes, ears) moves rigidly: nods (down) and small roll wiggles on prominent
  syllable nuclei, a slight lift with pitch, the style's head tilt, idle noise; eyelids blink;
* each wrist follows ``rest + engagement + beats + drift``; elbows come from 2-link IK with constant upper-arm and
  forearm lengths; hands (21 points) follow the wrist rigidly, rotated with the forearm, with finger curl;
* shoulders breathe, the whole body sways slightly in the image.

Coordinates are 1280x720 image pixels (x right, y down), the neck near (640, 300). Output arrays are
``(N, 3, 137)`` float32: rows x, y, confidence; confidence is 1 for the upper body and ears, 0 for hips, legs and
feet, which are placed below the frame (the 137 -> 121 conversion drops them).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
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
from .prosody import FPS, Prosody, extract_prosody

# ---------------------------------------------------------------------------------------------------------------
# Style factors and their distributions

HANDS: Final = ("right", "left", "both")
HAND_PROBABILITIES: Final = (0.4, 0.3, 0.3)
REST_POSES: Final = ("low", "clasped", "raised")
AMPLITUDE_RANGE: Final = (0.6, 1.5)  # log-uniform multiplier of gesture displacements
HEAD_TILT_RANGE: Final = (-8.0, 8.0)  # degrees, uniform; positive = clockwise on screen
GESTURE_RATE_RANGE: Final = (0.15, 0.6)  # uniform: fraction of syllable nuclei that may trigger a beat


@dataclass(frozen=True)
class Style:
    """The hidden per-segment style.

    Attributes:
        dominant_hand: ``"right"``, ``"left"`` (the speaker's own sides; right is image-left) or ``"both"``.
        amplitude: multiplier of beat and engagement displacements, in [0.6, 1.5].
        rest_pose: ``"low"`` (hands low in front), ``"clasped"`` (hands together mid-torso) or ``"raised"``
            (the dominant hand, the right one for ``"both"``, held up at chest height; the other hand low).
        head_tilt: head roll bias in degrees, positive = clockwise on screen (top of the head to the image right).
        gesture_rate: fraction of the most prominent syllable nuclei that trigger beats of the dominant hand(s).
    """

    dominant_hand: str
    amplitude: float
    rest_pose: str
    head_tilt: float
    gesture_rate: float

    def __post_init__(self) -> None:
        if self.dominant_hand not in HANDS:
            raise ValueError(f"dominant_hand must be one of {HANDS}, got {self.dominant_hand!r}")
        if self.rest_pose not in REST_POSES:
            raise ValueError(f"rest_pose must be one of {REST_POSES}, got {self.rest_pose!r}")
        if not 0.0 < self.amplitude <= 3.0:
            raise ValueError(f"amplitude must be in (0, 3], got {self.amplitude}")
        if not -30.0 <= self.head_tilt <= 30.0:
            raise ValueError(f"head_tilt must be within ±30 degrees, got {self.head_tilt}")
        if not 0.0 <= self.gesture_rate <= 1.0:
            raise ValueError(f"gesture_rate must be in [0, 1], got {self.gesture_rate}")

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def sample_style(rng: np.random.Generator, previous: Style | None = None) -> Style:
    """Draw a style; when ``previous`` is given, redraw until the dominant hand or the rest pose differs.

    Continuous values are rounded to 4 decimals so that the JSON labels equal the values used.
    """
    while True:
        hand = HANDS[int(rng.choice(len(HANDS), p=HAND_PROBABILITIES))]
        rest = REST_POSES[int(rng.integers(len(REST_POSES)))]
        lo, hi = np.log(AMPLITUDE_RANGE[0]), np.log(AMPLITUDE_RANGE[1])
        amplitude = round(float(np.exp(rng.uniform(lo, hi))), 4)
        tilt = round(float(rng.uniform(*HEAD_TILT_RANGE)), 4)
        rate = round(float(rng.uniform(*GESTURE_RATE_RANGE)), 4)
        if previous is None or (hand, rest) != (previous.dominant_hand, previous.rest_pose):
            return Style(hand, amplitude, rest, tilt, rate)


@dataclass(frozen=True)
class StyleSegment:
    """Frames ``[start_frame, end_frame)`` share one :class:`Style`."""

    start_frame: int
    end_frame: int
    style: Style

    def label(self) -> dict[str, object]:
        """JSON label ``{start_frame, end_frame, dominant_hand, amplitude, rest_pose, head_tilt, gesture_rate}``."""
        return {"start_frame": int(self.start_frame), "end_frame": int(self.end_frame), **self.style.to_dict()}

    @classmethod
    def from_label(cls, d: dict) -> StyleSegment:
        style = Style(str(d["dominant_hand"]), float(d["amplitude"]), str(d["rest_pose"]), float(d["head_tilt"]),
                      float(d["gesture_rate"]))
        return cls(int(d["start_frame"]), int(d["end_frame"]), style)


def check_segments(segments: Sequence[StyleSegment], num_frames: int) -> None:
    """Raise ``ValueError`` unless ``segments`` tile ``[0, num_frames)`` contiguously, in order, each non-empty."""
    if not segments:
        raise ValueError("at least one style segment is needed")
    expected = 0
    for seg in segments:
        if seg.start_frame != expected or seg.end_frame <= seg.start_frame:
            raise ValueError(f"style segments must tile the frames in order; got [{seg.start_frame}, "
                             f"{seg.end_frame}) where frame {expected} was expected to start")
        expected = seg.end_frame
    if expected != num_frames:
        raise ValueError(f"style segments end at frame {expected}, but the take has {num_frames} frames")


# ---------------------------------------------------------------------------------------------------------------
# The rig: a real mean pose plus constant arm lengths

FOREARM_RATIO: Final = 0.78  # forearm / upper-arm length (2D, both constant); anthropometric, see the docs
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
# Motion constants (pixels at the rig's scale, seconds, degrees)

# Hands are indexed 0 = right (image left, x < 0), 1 = left. SIDE is the outward x direction of each.
SIDE: Final = np.array([-1.0, 1.0])
SHOULDERS: Final = (R_SHOULDER, L_SHOULDER)
ELBOWS: Final = (R_ELBOW, L_ELBOW)
WRISTS: Final = (R_WRIST, L_WRIST)
HAND_OFFSETS: Final = (RIGHT_HAND_OFFSET, LEFT_HAND_OFFSET)

# Rest wrist targets (relative to the neck) and engagement displacements, in shoulder widths, as (lateral, down):
# the lateral component points towards the hand's own side (outwards) and is mirrored through SIDE.
REST_TARGETS: Final = {"low": (0.20, 0.93), "clasped": (0.06, 0.62), "raised": (0.20, 0.32)}
ENGAGE_DIRS: Final = {"low": (-0.05, -0.17), "clasped": (0.10, -0.10), "raised": (0.03, -0.06)}
# (weight, reach) per hand for each dominant-hand value: weight scales displacements, reach scales the gesture
# rate (a non-dominant hand beats only on the most prominent nuclei).
HAND_ROLES: Final = {"right": ((1.0, 1.0), (0.45, 0.35)), "left": ((0.45, 0.35), (1.0, 1.0)),
                     "both": ((0.85, 1.0), (0.85, 1.0))}

BEAT_PX: Final = 34.0
BEAT_LEAD_S: Final = 0.12
BEAT_SIGMA_S: Final = 0.13
BEAT_REBOUND: Final = 0.3
BEAT_SPAN_S: Final = 0.6
MIN_BEAT_INTERVAL_S: Final = 0.3
BEAT_SATURATION_PX: Final = 90.0
BEAT_OUTWARD: Final = 0.35
BEAT_ANGLE_SD_DEG: Final = 15.0
ENGAGE_SIGMA_S: Final = 0.5
WRIST_DRIFT_PX: Final = 4.0
HAND_COUPLING: Final = 0.5
HAND_WOBBLE_DEG: Final = 4.0

LIP_CLOSED_PX: Final = 1.5
LIP_OPEN_PX: Final = 20.0
LIP_SMOOTH_FRAMES: Final = 0.6
LIP_NOISE_PX: Final = 0.3

ACCENT_THRESHOLD: Final = 0.5  # nuclei at least this prominent move the head
NOD_PX: Final = 6.0
NOD_DELAY_S: Final = 0.03
NOD_SIGMA_S: Final = 0.12
NOD_ROLL_DEG: Final = 2.0
PITCH_LIFT_PX: Final = 1.2  # head lift per semitone above the median F0 (clipped at ±6 st)
HEAD_NOISE_DEG: Final = 0.8
HEAD_NOISE_PX: Final = 1.0
HEAD_PIVOT: Final = 0.3  # the head rotates about this fraction of the way from the neck to the nose tip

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
_FINGER_CURL_W: Final = (0.0, 0.35, 0.6, 0.8)
_THUMB_CURL_W: Final = (0.0, 0.15, 0.3, 0.4)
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


def _curl_weights() -> np.ndarray:
    """``(21,)`` finger-curl weight of each hand point (wrist and knuckles 0, tips most)."""
    w = np.zeros(21)
    w[1:5] = _THUMB_CURL_W
    for base in (5, 9, 13, 17):
        w[base : base + 4] = _FINGER_CURL_W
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


def beat_kernel(u: np.ndarray) -> np.ndarray:
    """Wrist displacement (along the stroke direction) ``u`` seconds after a beat's nucleus, dimensionless.

    A raise peaking 0.12 s before the nucleus and a smaller rebound 0.12 s after it: the fastest (downward)
    stroke velocity falls on the nucleus itself.
    """
    a = np.exp(-0.5 * ((u + BEAT_LEAD_S) / BEAT_SIGMA_S) ** 2)
    b = np.exp(-0.5 * ((u - BEAT_LEAD_S) / BEAT_SIGMA_S) ** 2)
    return a - BEAT_REBOUND * b


def nod_kernel(u: np.ndarray) -> np.ndarray:
    """Head nod displacement ``u`` seconds after an accent: a Gaussian bump peaking 30 ms after it."""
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


def _soft_clamp(r: np.ndarray, lo: float, hi: float, knee: float) -> np.ndarray:
    """Identity on ``[lo + knee, hi - knee]``, exponential approach to ``lo`` and ``hi`` outside (C¹)."""
    out = r.copy()
    over = r > hi - knee
    out[over] = hi - knee * np.exp(-(r[over] - (hi - knee)) / knee)
    under = r < lo + knee
    out[under] = lo + knee * np.exp((r[under] - (lo + knee)) / knee)
    return out


def two_link_ik(shoulder: np.ndarray, target: np.ndarray, upper: float, fore: float,
                side: float) -> tuple[np.ndarray, np.ndarray]:
    """Planar 2-link IK: ``(elbow, wrist)`` each ``(n, 2)`` for shoulders and wrist targets ``(n, 2)``.

    The shoulder-wrist distance is soft-clamped into the reachable annulus (never fully straight or folded),
    so the wrist may stop short of the target. The elbow bends outwards (``side`` = outward x sign: the elbow
    lies on the outer side of the shoulder-wrist line). Both segment lengths are exact.
    """
    d = target - shoulder
    r = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    total = upper + fore
    lo, hi = abs(upper - fore) + 0.04 * total, total - 0.04 * total
    rc = _soft_clamp(r, lo, hi, 0.08 * total)
    unit = d / r[:, None]
    wrist = shoulder + unit * rc[:, None]
    cos_a = np.clip((upper * upper + rc * rc - fore * fore) / (2.0 * upper * rc), -1.0, 1.0)
    theta = np.arctan2(unit[:, 1], unit[:, 0]) - side * np.arccos(cos_a)
    elbow = shoulder + upper * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return elbow, wrist


def _rotate(points: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate ``(n, k, 2)`` points by ``angle (n,)`` radians (image coordinates: positive = clockwise on screen)."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y = points[..., 0], points[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], axis=-1)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


# ---------------------------------------------------------------------------------------------------------------
# The generator


def _segment_params(segments: Sequence[StyleSegment], sw: float) -> np.ndarray:
    """``(S, 15)`` per-segment parameters: amplitude, tilt, rate, weights(2), reach(2), rest(2x2), engage(2x2)."""
    rows = []
    for seg in segments:
        st = seg.style
        roles = HAND_ROLES[st.dominant_hand]
        raised_hand = 1 if st.dominant_hand == "left" else 0
        rest, engage = [], []
        for h in range(2):
            pose = st.rest_pose if (st.rest_pose != "raised" or h == raised_hand) else "low"
            rx, ry = REST_TARGETS[pose]
            ex, ey = ENGAGE_DIRS[pose]
            rest += [SIDE[h] * rx * sw, ry * sw]
            engage += [SIDE[h] * ex * sw, ey * sw]
        rows.append([st.amplitude, st.head_tilt, st.gesture_rate, roles[0][0], roles[1][0], roles[0][1],
                     roles[1][1], *rest, *engage])
    return np.asarray(rows, np.float64)


def _select_beats(times: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    """Eligible events at least :data:`MIN_BEAT_INTERVAL_S` after the previously accepted one (greedy, in time)."""
    keep = np.zeros(len(times), bool)
    last = -np.inf
    for k in np.flatnonzero(eligible):
        if times[k] - last >= MIN_BEAT_INTERVAL_S:
            keep[k] = True
            last = times[k]
    return keep


def synthesize_pose(prosody: Prosody, segments: Sequence[StyleSegment], seed: int | np.random.SeedSequence, *,
                    rig: SpeakerRig | None = None, transition_frames: float = 20.0) -> np.ndarray:
    """OpenPose-137 keypoints ``(N, 3, 137)`` float32 (x, y, confidence) for ``prosody``'s N frames.

    ``segments`` must tile ``[0, N)``; style parameters cross-fade over ``transition_frames`` frames centred on
    each segment boundary. The same prosody, segments, seed and rig give identical arrays.
    """
    rig = rig or default_rig()
    n = prosody.num_frames
    fps = prosody.fps
    check_segments(segments, n)
    rng = np.random.default_rng(seed)
    base = rig.base
    sw = rig.shoulder_width
    t = (np.arange(n) + 0.5) / fps

    params = _crossfade(_segment_params(segments, sw), np.array([s.start_frame for s in segments]), n,
                        transition_frames)
    amp, tilt, rate = params[:, 0], params[:, 1], params[:, 2]
    weight, reach = params[:, 3:5], params[:, 5:7]
    rest, engage = params[:, 7:11].reshape(n, 2, 2), params[:, 11:15].reshape(n, 2, 2)

    # Random draws, always in this order and of sizes fixed by the input, for determinism.
    times, prom = prosody.nuclei_s, prosody.nuclei_prominence
    k = len(times)
    beat_angle = np.deg2rad(np.clip(rng.normal(0.0, BEAT_ANGLE_SD_DEG, k), -2.5 * BEAT_ANGLE_SD_DEG,
                                    2.5 * BEAT_ANGLE_SD_DEG))
    beat_jitter = rng.uniform(0.85, 1.15, k)
    roll_sign = np.where(rng.random(k) < 0.5, -1.0, 1.0)
    drift = smooth_noise(rng, n, 1.0 * fps, 4).reshape(n, 2, 2) * WRIST_DRIFT_PX
    wobble = smooth_noise(rng, n, 0.7 * fps, 2) * np.deg2rad(HAND_WOBBLE_DEG)
    curl_noise = smooth_noise(rng, n, 1.2 * fps, 2)
    lip_noise = smooth_noise(rng, n, 2.0, 1)[:, 0] * LIP_NOISE_PX
    head_noise = smooth_noise(rng, n, 1.3 * fps, 3)
    sway = smooth_noise(rng, n, 2.0 * fps, 2) * np.asarray(SWAY_PX)
    breath_period = rng.uniform(*BREATH_PERIOD_S)
    breath_phase = rng.uniform(0.0, 2.0 * np.pi)
    duration = n / fps
    gaps = rng.exponential(1.0 / BLINK_RATE_HZ, int(np.ceil(duration * BLINK_RATE_HZ * 2)) + 2) + BLINK_MIN_GAP_S
    blink_times = np.cumsum(gaps) - rng.uniform(0.0, 1.0 / BLINK_RATE_HZ)
    blink_times = blink_times[(blink_times > -1.0) & (blink_times < duration + 1.0)]

    # Events: beats per hand, accents for the head.
    ev_frame = np.clip(np.floor(times * fps).astype(np.int64), 0, max(n - 1, 0))
    speaking = 1.0 - prosody.pause.astype(np.float64)
    engagement = ndimage.gaussian_filter1d(speaking, ENGAGE_SIGMA_S * fps, mode="nearest")

    # Shoulders breathe (rise relative to the neck).
    breath = BREATH_PX * (0.5 - 0.5 * np.cos(2.0 * np.pi * t / breath_period + breath_phase))
    pts = np.repeat(base[None], n, axis=0)  # (n, 121, 2) neck-relative
    for s in SHOULDERS:
        pts[:, s, 1] -= breath

    curl_w = _curl_weights()
    jaw_w = _jaw_weights()
    beat_mag = np.zeros((n, 2))
    for h in range(2):
        if k:
            eligible = prom >= 1.0 - rate[ev_frame] * reach[ev_frame, h]
            chosen = _select_beats(times, eligible)
        else:
            chosen = np.zeros(0, bool)
        strength = (weight[ev_frame, h] * amp[ev_frame] * (0.6 + 0.4 * prom) * beat_jitter * BEAT_PX)[chosen]
        direction = np.array([SIDE[h] * BEAT_OUTWARD, -1.0]) / np.hypot(BEAT_OUTWARD, 1.0)
        ang = SIDE[h] * beat_angle[chosen]
        dirs = np.stack([np.cos(ang) * direction[0] - np.sin(ang) * direction[1],
                         np.sin(ang) * direction[0] + np.cos(ang) * direction[1]], axis=1)
        disp = _accumulate(times[chosen], strength[:, None] * dirs, beat_kernel, n, fps, BEAT_SPAN_S)
        mag = np.hypot(disp[:, 0], disp[:, 1])
        scale = np.where(mag > 1e-9, BEAT_SATURATION_PX * np.tanh(mag / BEAT_SATURATION_PX) / np.maximum(mag, 1e-9),
                         1.0)
        disp *= scale[:, None]
        beat_mag[:, h] = np.hypot(disp[:, 0], disp[:, 1])

        target = rest[:, h] + engage[:, h] * (engagement * amp * weight[:, h])[:, None] + disp + drift[:, h]
        shoulder = pts[:, SHOULDERS[h]]
        elbow, wrist = two_link_ik(shoulder, target, rig.upper_arm[h], rig.forearm[h], SIDE[h])
        pts[:, ELBOWS[h]] = elbow
        pts[:, WRISTS[h]] = wrist

        # Hand: the mean hand (relative to the mean wrist), fingers curled, rotated with the forearm.
        off = HAND_OFFSETS[h]
        hand0 = base[off : off + 21] - base[WRISTS[h]]
        palm = hand0[[0, 5, 9, 13, 17]].mean(axis=0)
        curl = np.clip(0.3 + 0.1 * curl_noise[:, h] - 0.3 * np.clip(beat_mag[:, h] / BEAT_PX, 0.0, 1.0), 0.0, 0.65)
        hand = hand0[None] + (curl[:, None, None] * curl_w[None, :, None]) * (palm - hand0)[None]
        mean_fore = np.arctan2(*(base[WRISTS[h]] - base[ELBOWS[h]])[::-1])
        fore = wrist - elbow
        angle = HAND_COUPLING * _wrap(np.arctan2(fore[:, 1], fore[:, 0]) - mean_fore) + wobble[:, h]
        pts[:, off : off + 21] = wrist[:, None, :] + _rotate(hand, angle)

    # Face: jaw and lips, blinks, then the rigid head motion.
    d0 = float(np.linalg.norm(base[LOWER_LIP_INNER] - base[UPPER_LIP_INNER]))
    drive = ndimage.gaussian_filter1d(prosody.loudness * speaking, LIP_SMOOTH_FRAMES, mode="nearest")
    opening = np.maximum(LIP_CLOSED_PX + (LIP_OPEN_PX - LIP_CLOSED_PX) * np.clip(drive, 0.0, 1.0) + lip_noise, 0.8)
    pts[:, :, 1] += (opening - d0)[:, None] * jaw_w[None, :]

    closure = np.clip(_accumulate(blink_times, np.ones((len(blink_times), 1)),
                                  lambda u: np.exp(-0.5 * (u / BLINK_SIGMA_S) ** 2), n, fps, 0.3)[:, 0], 0.0, 1.0)
    for up, low in _EYELIDS:
        a, b = FACE_OFFSET + up, FACE_OFFSET + low
        pts[:, a] += 0.85 * closure[:, None] * (pts[:, b] - pts[:, a])

    ears = np.stack([pts[:, FACE_OFFSET + 0] + np.array([-6.0, -4.0]),
                     pts[:, FACE_OFFSET + 16] + np.array([6.0, -4.0])], axis=1)  # (n, 2, 2) R, L ear
    accent = prom >= ACCENT_THRESHOLD
    nods = _accumulate(times[accent], np.stack([prom[accent], prom[accent] * roll_sign[accent]], axis=1),
                       nod_kernel, n, fps, 0.5)
    pitch = ndimage.gaussian_filter1d(np.clip(prosody.pitch_st, -6.0, 6.0), 3.0, mode="nearest")
    roll = np.deg2rad(tilt + NOD_ROLL_DEG * nods[:, 1] + HEAD_NOISE_DEG * head_noise[:, 0])
    shift = np.stack([HEAD_NOISE_PX * 2.0 * head_noise[:, 1],
                      NOD_PX * nods[:, 0] - PITCH_LIFT_PX * pitch + HEAD_NOISE_PX * head_noise[:, 2]], axis=1)
    pivot = HEAD_PIVOT * base[HEAD_ROOT]
    head_idx = list(_HEAD_POINTS)
    head = np.concatenate([pts[:, head_idx], ears], axis=1) - pivot
    head = _rotate(head, roll) + pivot + shift[:, None, :]
    pts[:, head_idx] = head[:, : len(head_idx)]
    ears = head[:, len(head_idx) :]

    return _to_openpose(pts, ears, sway, rig)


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
                       transition_frames: float = 20.0) -> SyntheticTake:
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
    pose = synthesize_pose(prosody, segments, motion_seq, rig=rig, transition_frames=transition_frames)
    return SyntheticTake(pose, segments, prosody)


__all__ = [
    "FPS",
    "HANDS",
    "REST_POSES",
    "SpeakerRig",
    "Style",
    "StyleSegment",
    "SyntheticTake",
    "beat_kernel",
    "check_segments",
    "default_rig",
    "nod_kernel",
    "sample_style",
    "smooth_noise",
    "synthesize_pose",
    "synthesize_speaker",
    "two_link_ik",
]
