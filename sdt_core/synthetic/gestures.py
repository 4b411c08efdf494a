"""Gesture planning: Kendon's gesture units and phrases on McNeill's gesture space, timed to prosodic prominence.

A **gesture unit** runs from the moment the hands leave a rest position to the moment they return (Kendon 1980,
2004). Inside it, **gesture phrases** follow one another: an optional *preparation* brings the hand to where the
stroke starts, the *stroke* carries the effort and ends on the prominent syllable, a *post-stroke hold* keeps the
hand there while speech goes on, and the next phrase starts from the hold. A pause long enough ends the unit with
a *retraction* to rest (partial when the next unit comes too soon); the rest position may then change.

Positions are in **gesture-space coordinates** ``(u, v)`` in shoulder widths: ``u`` away from the body's midline
toward the hand's own side, ``v`` down from the neck. McNeill's (1992) sectors are used as regions: centre-centre
``u < 0.2``, centre ``u < 0.45``, periphery beyond the shoulders, extreme periphery past the reach of a bent
arm. Stroke forms (:data:`FORM_SPECS`) each have a path in that space, a hand shape and a head movement:

* ``beat``: a short down-up flick of a loose hand where the hand already is;
* ``present``: palm-up open hand moving forward-outward and up from the centre (present / offer);
* ``sweep``: open palm-down hand moving laterally from the centre-centre to the periphery;
* ``point``: index extended, the arm reaching out and up into the periphery (deictic);
* ``frame``: two flat hands, palms facing each other, moving apart (size) or down together (frame);
* ``chop``: a flat vertical hand cutting down;
* ``rotate``: an open hand circling (cyclic gesture).

The planner only decides *where and when*: :func:`plan_gestures` returns per-hand via-point tracks and additive
overlays, which :mod:`.speaker` turns into joint positions with the constant-length chains of :mod:`.kinematics`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from .kinematics import ViaTrack, shape_vector
from .prosody import Prosody
from .style import FORMS, Style, StyleSegment, segment_at

# ---------------------------------------------------------------------------------------------------------------
# Hand shapes (MCP, PIP of the fingers; thumb; palm roll; pitch toward the camera; wrist deviation), radians

_PI: Final = float(np.pi)
HAND_SHAPES: Final = {
    "relaxed": shape_vector((0.55, 0.65), 0.35, 1.1, 0.55, 0.0),
    "rest_low": shape_vector((0.45, 0.55), 0.25, 1.35, 0.35, -0.15),
    "hanging": shape_vector((0.35, 0.45), 0.2, 1.5, 0.1, 0.0),
    "clasp": shape_vector((0.9, 1.0), 0.45, 1.4, 0.6, -0.35),
    "palm_up": shape_vector((0.08, 0.12), 0.05, 0.88 * _PI, 0.75, 0.3),
    "half_open": shape_vector((0.35, 0.4), 0.2, 0.45 * _PI, 0.6, 0.1),
    "palm_down": shape_vector((0.12, 0.15), 0.08, 0.1, 0.35, 0.0),
    "point": shape_vector((1.35, 1.6), 0.6, 0.35, 0.15, 0.0, index=(0.05, 0.05)),
    "vertical": shape_vector((0.1, 0.12), 0.15, 0.5 * _PI, 0.45, -0.25),
    "open": shape_vector((0.15, 0.2), 0.1, 0.7 * _PI, 0.6, 0.15),
}


@dataclass(frozen=True)
class RestPose:
    """A rest position of one hand: ``(u, v)`` in shoulder widths and a hand shape name."""

    u: float
    v: float
    shape: str


# Rest positions (per hand, mirrored); "raised" holds the dominant hand at chest height, the other one low.
REST_SPECS: Final = {
    "low": RestPose(0.3, 0.88, "rest_low"),
    "clasped": RestPose(0.05, 0.66, "clasp"),
    "raised": RestPose(0.22, 0.42, "relaxed"),
    "sides": RestPose(0.6, 0.98, "hanging"),
}
SUPPORT_POSE: Final = RestPose(0.14, 0.62, "relaxed")  # the non-dominant hand held in front, asymmetric gestures
SUPPORT_SPREAD: Final = (0.12, 0.08)  # where exactly: uniform within ± these of SUPPORT_POSE (u, v)


@dataclass(frozen=True)
class FormSpec:
    """A stroke form: stroke length at energy 1 (s), base frequency, chance of being two-handed (for a
    one-handed style), the hand shapes at the stroke's start and end, and the head's movement with it
    (yaw toward the gesturing side, pitch chin-down, roll toward the gesturing side; degrees)."""

    duration_s: float
    weight: float
    two_handed: float
    shape_start: str
    shape_end: str
    head: tuple[float, float, float]


FORM_SPECS: Final = {
    "beat": FormSpec(0.26, 1.0, 0.2, "relaxed", "relaxed", (0.0, 3.0, 0.0)),
    "present": FormSpec(0.38, 0.8, 0.35, "half_open", "palm_up", (0.0, -2.0, 4.0)),
    "sweep": FormSpec(0.46, 0.6, 0.3, "palm_down", "palm_down", (9.0, 0.0, 0.0)),
    "point": FormSpec(0.36, 0.5, 0.0, "point", "point", (12.0, 0.0, 0.0)),
    "frame": FormSpec(0.4, 0.5, 0.85, "vertical", "vertical", (0.0, 2.0, 0.0)),
    "chop": FormSpec(0.28, 0.5, 0.25, "vertical", "vertical", (0.0, 4.0, 0.0)),
    "rotate": FormSpec(0.9, 0.4, 0.3, "open", "open", (0.0, 0.0, 3.0)),
}
if tuple(FORM_SPECS) != FORMS:  # pragma: no cover - a consistency check of the two tables
    raise AssertionError("FORM_SPECS must list the forms of style.FORMS in order")

PREFERRED_WEIGHT: Final = 4.0  # the style's preferred form is this many times more likely than its base weight
REPEAT_FORM_P: Final = 0.45  # chance that a phrase repeats the previous form of its unit (a catchment)
APEX_DELAY_S: Final = 0.03  # the stroke ends this long after its syllable nucleus
PREP_S: Final = 0.42  # preparation length at energy 1
MIN_PREP_S: Final = 0.22  # less time than this: the stroke starts from where the hand is (no preparation)
MIN_MOVE_S: Final = 0.18
RETRACT_S: Final = 0.7
RETRACT_PAUSE_S: Final = 0.45  # a silence this long between strokes ends the gesture unit
MAX_HOLD_S: Final = 3.0  # a gap this long without strokes ends the unit even without a pause
MIN_STROKE_INTERVAL_S: Final = 0.45  # between the nuclei of consecutive strokes of one speaker, at energy 1
ASYMMETRIC_P: Final = 0.3  # share of two-handed strokes where the other hand makes a half-size version
SUPPORT_P: Final = (0.4, 0.6)  # chance that the idle hand holds in front during a one-handed unit (single, both)
REST_CHANGE_P: Final = 0.5  # chance that a retraction ends in another rest pose than the style's
SUPERIMPOSED_BEAT_SW: Final = 0.18  # shoulder widths, beats on the holds
BEAT_MIN_INTERVAL_S: Final = 0.25
PATH_SCALE: Final = 0.6  # every stroke path is this size at amplitude 1 (the calibration's knob)
PHRASE_JITTER_SW: Final = 0.03  # each phrase starts from the unit's home moved by this much (standard deviation)
REST_PULL: Final = 0.5  # share of the rest position's offset from REST_CENTRE that moves the unit's home
REST_CENTRE: Final = np.array([0.3, 0.7])
HOME_U: Final = (0.1, 0.6)
HOME_V: Final = (0.45, 0.78)
ROTATE_RADIUS: Final = 0.07
ROTATE_CYCLES: Final = 1.5


@dataclass(frozen=True)
class StrokeEvent:
    """One planned stroke: its nucleus time, form, the hands that make it and whether both move alike."""

    time: float
    form: str
    hands: tuple[int, ...]
    symmetric: bool
    prominence: float


@dataclass(frozen=True)
class GestureUnit:
    """A gesture unit: ``start``/``end`` seconds (from leaving rest to being back) and the hands that moved."""

    start: float
    end: float
    hands: tuple[int, ...]


@dataclass
class GesturePlan:
    """The planner's output.

    Attributes:
        tracks: per hand (0 right, 1 left), a :class:`ViaTrack` of ``[u, v, *hand shape]`` (14 values).
        overlay: ``(n, 2, 2)`` additive ``(u, v)`` displacements (superimposed beats, rotations), shoulder widths.
        head: a :class:`ViaTrack` of head ``(yaw, pitch, roll)`` in degrees (gesture-tied turns, nods, tilts).
        strokes: every stroke, in time order.
        units: every gesture unit (from leaving rest to being back), with the hands that took part.
        rest_changes: times (s) at which a retraction ended in another rest pose than the style's.
    """

    tracks: tuple[ViaTrack, ViaTrack]
    overlay: np.ndarray
    head: ViaTrack
    strokes: list[StrokeEvent] = field(default_factory=list)
    units: list[GestureUnit] = field(default_factory=list)
    rest_changes: list[float] = field(default_factory=list)


def rest_value(rest: str, hand: int, style: Style) -> np.ndarray:
    """The 14-vector ``[u, v, shape]`` of ``hand`` resting in ``rest`` under ``style``."""
    raised_hand = 1 if style.dominant_hand == "left" else 0
    spec = REST_SPECS[rest]
    if rest == "raised" and hand != raised_hand:
        spec = REST_SPECS["low"]
    return np.array([spec.u, spec.v, *HAND_SHAPES[spec.shape]])


def _pose(uv: np.ndarray, shape: str) -> np.ndarray:
    return np.array([uv[0], uv[1], *HAND_SHAPES[shape]])


def _stroke_path(form: str, home: np.ndarray, amp: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Start and end ``(u, v)`` of a stroke of ``form`` around the phrase's home position."""
    hu, hv = home
    amp = amp * PATH_SCALE
    if form == "beat":
        return np.array([hu, hv - 0.07 * amp]), np.array([hu, hv + 0.05 * amp])
    if form == "present":
        return np.array([hu - 0.1 * amp, hv + 0.07 * amp]), np.array([hu + 0.14 * amp, hv - 0.05 * amp])
    if form == "sweep":  # from the centre-centre out toward the periphery
        return np.array([max(0.0, hu - 0.22 * amp), hv + 0.02]), np.array([hu + 0.22 * amp, hv + 0.05])
    if form == "point":  # reach out and up into the periphery
        reach = 0.3 + 0.2 * rng.random()
        return np.array([hu, hv]), np.array([hu + reach * amp, hv - (0.1 + 0.15 * rng.random()) * amp])
    if form == "frame":
        if rng.random() < 0.5:  # size: the hands move apart
            return np.array([max(0.04, hu - 0.14 * amp), hv - 0.05]), np.array([hu + 0.14 * amp, hv - 0.05])
        return np.array([hu, hv - 0.12 * amp]), np.array([hu, hv + 0.08 * amp])  # frame: down together
    if form == "chop":
        return np.array([hu, hv - 0.25 * amp]), np.array([hu, hv + 0.08 * amp])
    if form == "rotate":
        return np.array([hu, hv]), np.array([hu + 0.05 * amp, hv])
    raise ValueError(f"unknown stroke form {form!r}")


def _choose_form(style: Style, previous: str | None, pitch_st: float, prominence: float,
                 rng: np.random.Generator) -> str:
    """A form for the next phrase: the unit's previous form again (catchment), else by weight, favouring the
    style's preferred form, palm-up presentations on high pitch and chops or points on the strongest accents."""
    if previous is not None and rng.random() < REPEAT_FORM_P:
        return previous
    w = np.array([FORM_SPECS[f].weight for f in FORMS])
    w[FORMS.index(style.preferred_form)] *= PREFERRED_WEIGHT
    if pitch_st > 2.0:
        w[FORMS.index("present")] *= 1.5
    if prominence > 0.9:
        w[FORMS.index("chop")] *= 1.5
        w[FORMS.index("point")] *= 1.5
    return FORMS[int(rng.choice(len(FORMS), p=w / w.sum()))]


def _select_strokes(prosody: Prosody, segments: Sequence[StyleSegment]) -> list[int]:
    """Indices of the syllable nuclei that carry strokes: prominent enough for the style's rate, in speech, and
    far enough from the previous stroke for the style's energy."""
    fps = prosody.fps
    chosen: list[int] = []
    last = -np.inf
    for k, (t, p) in enumerate(zip(prosody.nuclei_s, prosody.nuclei_prominence, strict=True)):
        frame = min(int(t * fps), prosody.num_frames - 1)
        style = segment_at(segments, frame).style
        if p < 1.0 - style.gesture_rate or prosody.pause[frame]:
            continue
        if t - last >= MIN_STROKE_INTERVAL_S / np.sqrt(style.energy):
            chosen.append(k)
            last = t
    return chosen


def _pauses(prosody: Prosody) -> list[tuple[float, float]]:
    """``(start, end)`` seconds of every pause run."""
    p = np.concatenate([[False], prosody.pause.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(p.astype(np.int8)))
    return [(a / prosody.fps, b / prosody.fps) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _units(times: np.ndarray, pauses: list[tuple[float, float]]) -> list[tuple[list[int], float | None]]:
    """Group stroke times into gesture units: ``[(stroke positions, start of the ending pause or None)]``.

    A unit ends where a pause of at least :data:`RETRACT_PAUSE_S` lies between two strokes, or where strokes are
    more than :data:`MAX_HOLD_S` apart.
    """
    long_pauses = [(a, b) for a, b in pauses if b - a >= RETRACT_PAUSE_S]
    units: list[tuple[list[int], float | None]] = []
    current: list[int] = []
    for i, t in enumerate(times):
        if current:
            prev = times[current[-1]]
            between = [a for a, b in long_pauses if a >= prev and b <= t + 0.2]
            if between or t - prev > MAX_HOLD_S:
                units.append((current, between[0] if between else None))
                current = []
        current.append(i)
    if current:
        after = [a for a, _ in long_pauses if a >= times[current[-1]]]
        units.append((current, after[0] if after else None))
    return units


def plan_gestures(prosody: Prosody, segments: Sequence[StyleSegment], rng: np.random.Generator) -> GesturePlan:
    """Plan every gesture unit, phrase and superimposed beat of a recording (see the module docstring).

    Random draws come from ``rng`` in a fixed order, so the same inputs give the same plan.
    """
    n, fps = prosody.num_frames, prosody.fps
    first = segments[0].style
    tracks = (ViaTrack(rest_value(first.rest_pose, 0, first)), ViaTrack(rest_value(first.rest_pose, 1, first)))
    head = ViaTrack(np.zeros(3))
    plan = GesturePlan(tracks, np.zeros((n, 2, 2)), head)
    chosen = _select_strokes(prosody, segments)
    times = prosody.nuclei_s[chosen]
    pauses = _pauses(prosody)
    units = _units(times, pauses)
    for u_index, (members, pause_start) in enumerate(units):
        t0 = float(times[members[0]])
        style = segment_at(segments, int(t0 * fps)).style
        next_start = float(times[units[u_index + 1][0][0]]) if u_index + 1 < len(units) else np.inf
        _plan_unit(plan, prosody, [chosen[m] for m in members], style, pause_start, next_start, rng)
    _superimposed_beats(plan, prosody, segments, set(chosen), rng)
    return plan


def _lead_hand(style: Style, rng: np.random.Generator) -> int:
    if style.dominant_hand == "right":
        return 0
    if style.dominant_hand == "left":
        return 1
    return int(rng.integers(2))


def _plan_unit(plan: GesturePlan, prosody: Prosody, nuclei: list[int], style: Style, pause_start: float | None,
               next_start: float, rng: np.random.Generator) -> None:
    """One gesture unit: preparation, strokes with holds, then a (partial) retraction."""
    amp, energy = style.amplitude, style.energy
    speed = 1.0 / np.sqrt(energy)
    lead = _lead_hand(style, rng)
    other = 1 - lead
    # The unit's home in the gesture space: drawn, bigger speakers further out, and pulled toward where the lead
    # hand rests (a speaker who rests the hands high gestures higher, one who lets them hang gestures wider).
    resting = plan.tracks[lead].last_value[:2]
    home = np.array([rng.uniform(*HOME_U) + 0.12 * (amp - 1.0), rng.uniform(*HOME_V)])
    home += REST_PULL * (resting - REST_CENTRE)
    support = rng.random() < SUPPORT_P[1 if style.dominant_hand == "both" else 0]
    support_uv = np.array([SUPPORT_POSE.u, SUPPORT_POSE.v]) + rng.uniform(-1.0, 1.0, 2) * SUPPORT_SPREAD
    active = {lead}
    previous_form: str | None = None
    stroke_end = 0.0
    unit_start = np.inf
    for k in nuclei:
        t_nucleus = float(prosody.nuclei_s[k])
        p = float(prosody.nuclei_prominence[k])
        form = _choose_form(style, previous_form, float(prosody.nuclei_pitch_st[k]), p, rng)
        spec = FORM_SPECS[form]
        two_p = spec.two_handed * (1.8 if style.dominant_hand == "both" else 1.0)
        two = rng.random() < min(two_p, 0.95)
        asymmetric = two and rng.random() < ASYMMETRIC_P
        phrase_home = home + rng.normal(0.0, PHRASE_JITTER_SW, 2)
        start_uv, end_uv = _stroke_path(form, phrase_home, amp, rng)
        t_end = t_nucleus + APEX_DELAY_S
        duration = spec.duration_s * speed
        hands = (lead, other) if two else (lead,)
        for h in hands:
            scale = 0.5 if (asymmetric and h == other) else 1.0
            s_uv = phrase_home + (start_uv - phrase_home) * scale
            e_uv = phrase_home + (end_uv - phrase_home) * scale
            began = _stroke(plan.tracks[h], s_uv, e_uv, spec, t_end, duration, speed)
            unit_start = min(unit_start, began)
            active.add(h)
        if support and other not in active:
            track = plan.tracks[other]
            begin = max(track.last_time, t_end - duration - PREP_S * speed)
            track.move(begin, begin + PREP_S * speed, _pose(support_uv, SUPPORT_POSE.shape))
            active.add(other)
        if form == "rotate":
            _rotation_overlay(plan.overlay, hands, t_end - duration, duration, amp, prosody.fps)
        _head_cue(plan.head, spec, lead, t_end - duration, duration, speed)
        plan.strokes.append(StrokeEvent(t_nucleus, form, tuple(sorted(hands)), two and not asymmetric, p))
        previous_form = form
        stroke_end = max(stroke_end, t_end)
    # Retract shortly after the unit's ending pause begins (or after a long hold when no pause ends it).
    t_ret = max(stroke_end + 0.3, pause_start + 0.1 if pause_start is not None else stroke_end + 1.2)
    rest = style.rest_pose
    if rng.random() < REST_CHANGE_P:
        rest = str(rng.choice([r for r in REST_SPECS if r != style.rest_pose]))
        plan.rest_changes.append(t_ret)
    available = next_start - PREP_S * speed - 0.3 - t_ret
    ret = RETRACT_S * speed
    unit_end = t_ret
    for h in (0, 1):  # an idle hand follows too when the rest pose changes
        track = plan.tracks[h]
        begin = max(t_ret, track.last_time)
        target = rest_value(rest, h, style)
        if available >= ret + 0.1:
            track.move(begin, begin + ret, target)
        elif available >= 0.35:  # partial retraction: half way, back into the next unit's preparation
            track.move(begin, begin + max(MIN_MOVE_S, available - 0.05), 0.5 * (track.last_value + target))
        unit_end = max(unit_end, track.last_time)
    plan.units.append(GestureUnit(unit_start, unit_end, tuple(sorted(active))))


def _stroke(track: ViaTrack, start_uv: np.ndarray, end_uv: np.ndarray, spec: FormSpec, t_end: float,
            duration: float, speed: float) -> float:
    """Add (preparation +) stroke to one hand's track, ending at ``t_end``; returns when the hand began moving."""
    t_start = t_end - duration
    began = t_start
    if t_start - track.last_time >= MIN_PREP_S:
        prep = PREP_S * speed
        began = max(track.last_time, t_start - prep)
        track.move(began, t_start, _pose(start_uv, spec.shape_start))
    else:  # too close to the previous phrase: the stroke starts where the hand is
        here = track.last_value[:2]
        end_uv = here + (end_uv - start_uv)
        t_start = max(track.last_time, t_end - duration)
        if t_end - t_start < MIN_MOVE_S:
            t_end = t_start + MIN_MOVE_S
        began = t_start
    track.move(t_start, t_end, _pose(end_uv, spec.shape_end))
    return began


def _head_cue(head: ViaTrack, spec: FormSpec, lead: int, start: float, duration: float, speed: float) -> None:
    """The head turns and tilts with a stroke (toward the gesturing side) and relaxes after it."""
    side = -1.0 if lead == 0 else 1.0  # image direction of the lead hand: right hand = image left
    yaw, pitch, roll = spec.head
    target = np.array([side * yaw, pitch, side * roll])
    begin = max(start, head.last_time)
    head.move(begin, begin + duration + 0.1, target)
    head.move(begin + duration + 0.1 + 0.5 * speed, begin + duration + 0.1 + 0.5 * speed + 0.6, np.zeros(3))


def _rotation_overlay(overlay: np.ndarray, hands: tuple[int, ...], start: float, duration: float, amp: float,
                      fps: int) -> None:
    """A circling wrist (cyclic gesture), faded in and out with a raised cosine."""
    n = overlay.shape[0]
    t = (np.arange(n) + 0.5) / fps
    s = (t - start) / duration
    inside = (s > 0) & (s < 1)
    if not inside.any():
        return
    env = 0.5 - 0.5 * np.cos(2.0 * np.pi * s[inside])
    phase = 2.0 * np.pi * ROTATE_CYCLES * s[inside]
    r = ROTATE_RADIUS * amp
    for h in hands:
        overlay[inside, h, 0] += r * env * np.sin(phase)
        overlay[inside, h, 1] += r * env * (1.0 - np.cos(phase)) * 0.8


def beat_kernel(u: np.ndarray) -> np.ndarray:
    """Displacement (along the beat direction) ``u`` seconds after a nucleus: a lift 0.12 s before it, the
    fastest downward motion on it, a smaller rebound 0.12 s after it."""
    a = np.exp(-0.5 * ((u + 0.12) / 0.13) ** 2)
    b = np.exp(-0.5 * ((u - 0.12) / 0.13) ** 2)
    return a - 0.3 * b


def _superimposed_beats(plan: GesturePlan, prosody: Prosody, segments: Sequence[StyleSegment], used: set[int],
                        rng: np.random.Generator) -> None:
    """Small beats on the nuclei that carry no stroke, made by the hands that are holding inside a unit."""
    n, fps = prosody.num_frames, prosody.fps
    t = (np.arange(n) + 0.5) / fps
    active = np.zeros((n, 2), bool)
    for unit in plan.units:
        inside = (t >= unit.start) & (t <= unit.end)
        for h in unit.hands:
            active[inside, h] = True
    last = -np.inf
    for k, (tk, p) in enumerate(zip(prosody.nuclei_s, prosody.nuclei_prominence, strict=True)):
        jitter = rng.uniform(0.85, 1.15)
        frame = min(int(tk * fps), n - 1)
        style = segment_at(segments, frame).style
        if k in used or not active[frame].any() or p < 1.0 - min(1.0, 3.0 * style.gesture_rate):
            continue
        if tk - last < BEAT_MIN_INTERVAL_S or any(abs(s.time - tk) < 0.2 for s in plan.strokes):
            continue
        last = tk
        size = SUPERIMPOSED_BEAT_SW * style.amplitude * np.sqrt(style.energy) * (0.6 + 0.4 * p) * jitter
        span = np.abs(t - tk) < 0.6
        disp = beat_kernel(t[span] - tk) * size
        for h in np.flatnonzero(active[frame]):
            plan.overlay[span, h, 0] -= 0.2 * disp
            plan.overlay[span, h, 1] -= disp


__all__ = ["FORM_SPECS", "HAND_SHAPES", "REST_SPECS", "FormSpec", "GesturePlan", "GestureUnit", "RestPose",
           "StrokeEvent",
           "beat_kernel", "plan_gestures", "rest_value"]
