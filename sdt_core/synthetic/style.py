"""The hidden per-segment style of the procedural speaker: what the audio does not determine.

A :class:`Style` holds the factors a template can capture and a regression cannot: which hand gestures, how big
and how fast, where the hands rest, the head's habitual tilt, how often strokes come and which stroke form the
speaker favours. Segments of a recording (:class:`StyleSegment`) each carry one style; the distributions are
written out in ``docs/benchmark_dataset.md`` §5.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Final

import numpy as np

HANDS: Final = ("right", "left", "both")
HAND_PROBABILITIES: Final = (0.4, 0.3, 0.3)
REST_POSES: Final = ("low", "clasped", "raised", "sides")
# The stroke vocabulary (see :mod:`.gestures`): beat, palm-up present/offer, lateral sweep, deictic point,
# two-handed frame/size, chop, rotation.
FORMS: Final = ("beat", "present", "sweep", "point", "frame", "chop", "rotate")
AMPLITUDE_RANGE: Final = (0.6, 1.5)  # log-uniform multiplier of stroke sizes
ENERGY_RANGE: Final = (0.7, 1.4)  # log-uniform multiplier of movement speed
HEAD_TILT_RANGE: Final = (-8.0, 8.0)  # degrees, uniform; positive = clockwise on screen
GESTURE_RATE_RANGE: Final = (0.35, 0.85)  # uniform: fraction of syllable nuclei that may carry a stroke


@dataclass(frozen=True)
class Style:
    """The hidden per-segment style.

    Attributes:
        dominant_hand: ``"right"``, ``"left"`` (the speaker's own sides; right is image-left) or ``"both"``
            (two-handed gesture units are common, either hand may lead).
        amplitude: multiplier of stroke sizes, in [0.6, 1.5]; larger strokes also reach further into the
            periphery of the gesture space.
        rest_pose: where the hands rest between gesture units: ``"low"`` (low in front), ``"clasped"`` (together
            mid-torso), ``"raised"`` (the dominant hand, the right one for ``"both"``, held at chest height, the
            other low) or ``"sides"`` (arms hanging). Retractions sometimes end in another rest pose.
        head_tilt: head roll bias in degrees, positive = clockwise on screen (top of the head to the image right).
        gesture_rate: fraction of the most prominent syllable nuclei that may carry a stroke.
        preferred_form: the stroke form this speaker favours (one of :data:`FORMS`).
        energy: movement speed multiplier in [0.7, 1.4]: shorter strokes and preparations, more beats on holds.
    """

    dominant_hand: str
    amplitude: float
    rest_pose: str
    head_tilt: float
    gesture_rate: float
    preferred_form: str = "beat"
    energy: float = 1.0

    def __post_init__(self) -> None:
        if self.dominant_hand not in HANDS:
            raise ValueError(f"dominant_hand must be one of {HANDS}, got {self.dominant_hand!r}")
        if self.rest_pose not in REST_POSES:
            raise ValueError(f"rest_pose must be one of {REST_POSES}, got {self.rest_pose!r}")
        if self.preferred_form not in FORMS:
            raise ValueError(f"preferred_form must be one of {FORMS}, got {self.preferred_form!r}")
        if not 0.0 < self.amplitude <= 3.0:
            raise ValueError(f"amplitude must be in (0, 3], got {self.amplitude}")
        if not 0.25 <= self.energy <= 3.0:
            raise ValueError(f"energy must be in [0.25, 3], got {self.energy}")
        if not -30.0 <= self.head_tilt <= 30.0:
            raise ValueError(f"head_tilt must be within ±30 degrees, got {self.head_tilt}")
        if not 0.0 <= self.gesture_rate <= 1.0:
            raise ValueError(f"gesture_rate must be in [0, 1], got {self.gesture_rate}")

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


def _log_uniform(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(np.exp(rng.uniform(np.log(lo_hi[0]), np.log(lo_hi[1]))))


def sample_style(rng: np.random.Generator, previous: Style | None = None) -> Style:
    """Draw a style; when ``previous`` is given, redraw until the dominant hand or the rest pose differs.

    Continuous values are rounded to 4 decimals so that the JSON labels equal the values used.
    """
    while True:
        hand = HANDS[int(rng.choice(len(HANDS), p=HAND_PROBABILITIES))]
        rest = REST_POSES[int(rng.integers(len(REST_POSES)))]
        amplitude = round(_log_uniform(rng, AMPLITUDE_RANGE), 4)
        tilt = round(float(rng.uniform(*HEAD_TILT_RANGE)), 4)
        rate = round(float(rng.uniform(*GESTURE_RATE_RANGE)), 4)
        form = FORMS[int(rng.integers(len(FORMS)))]
        energy = round(_log_uniform(rng, ENERGY_RANGE), 4)
        if previous is None or (hand, rest) != (previous.dominant_hand, previous.rest_pose):
            return Style(hand, amplitude, rest, tilt, rate, form, energy)


@dataclass(frozen=True)
class StyleSegment:
    """Frames ``[start_frame, end_frame)`` share one :class:`Style`."""

    start_frame: int
    end_frame: int
    style: Style

    def label(self) -> dict[str, object]:
        """JSON label: ``start_frame``, ``end_frame`` and every field of the style."""
        return {"start_frame": int(self.start_frame), "end_frame": int(self.end_frame), **self.style.to_dict()}

    @classmethod
    def from_label(cls, d: dict) -> StyleSegment:
        """Read a label; version-1 labels (without ``preferred_form`` and ``energy``) get the defaults."""
        style = Style(str(d["dominant_hand"]), float(d["amplitude"]), str(d["rest_pose"]), float(d["head_tilt"]),
                      float(d["gesture_rate"]), str(d.get("preferred_form", "beat")), float(d.get("energy", 1.0)))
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


def segment_at(segments: Sequence[StyleSegment], frame: int) -> StyleSegment:
    """The segment that holds ``frame`` (clamped to the first and last)."""
    for seg in segments:
        if frame < seg.end_frame:
            return seg
    return segments[-1]


__all__ = ["AMPLITUDE_RANGE", "ENERGY_RANGE", "FORMS", "GESTURE_RATE_RANGE", "HANDS", "HAND_PROBABILITIES",
           "HEAD_TILT_RANGE", "REST_POSES", "Style", "StyleSegment", "check_segments", "sample_style", "segment_at"]
