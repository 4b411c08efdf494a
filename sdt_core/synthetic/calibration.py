"""Calibration of the procedural speaker: its motion statistics against targets and against real speakers.

:func:`calibrate` measures a keypoint set with :func:`sdt_core.evaluation.motion.motion_stats` and checks it
against :data:`TARGETS` (how much a person talking moves: the figures of the authors' model on real video) and
against the nine real speakers of the reference's global statistics table (:func:`real_speaker_ranges`): the
whole-recording wrist std per axis must lie inside their range, the mean and std of every body keypoint close to
it. ``experiments/speaker_calibration.py`` prints the report that ``docs/benchmark_dataset.md`` records.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from ..data import SPEAKER_STATS
from ..errors import DataError
from ..evaluation.motion import MotionStats, motion_stats
from ..keypoints import L_SHOULDER, L_WRIST, R_SHOULDER, R_WRIST

# (low, high) in shoulder widths, or shares.
TARGETS: Final = {
    "window_std": (0.06, 0.10),  # within-4 s wrist std; the authors' model on real video: 6.9 %
    "speed": (0.02, 0.035),  # wrist speed per frame at 15 fps; the authors' model: 2.65 %
    "high_share": (0.0, 0.1),  # share of wrist velocity power above 4 Hz; the authors' model: 0.05
    "limb_spread": (0.0, 1e-3),  # (max - min) / mean of every arm segment and the shoulder span
}
BODY_POINTS: Final = {0: "nose", 1: "right shoulder", 2: "right elbow", 3: "right wrist", 4: "left shoulder",
                      5: "left elbow", 6: "left wrist", 7: "right eye", 8: "left eye"}
MEAN_MARGIN: Final = 0.1  # shoulder widths a body point's mean may lie outside the real speakers' range
STD_FACTOR: Final = (0.5, 1.5)  # a body point's std may lie this far below the lowest / above the highest real one


@dataclass(frozen=True)
class SpeakerRanges:
    """Per-keypoint statistics of real speakers in shoulder widths: ``mean``/``std`` ``(S, 121, 2)``."""

    names: tuple[str, ...]
    mean: np.ndarray
    std: np.ndarray

    def whole_wrist_std(self) -> np.ndarray:
        """``(S, 2, 2)``: every speaker's (right, left) wrist × (x, y) std over the whole dataset."""
        return self.std[:, [R_WRIST, L_WRIST]]


def real_speaker_ranges(stats_path: str | Path = SPEAKER_STATS) -> SpeakerRanges:
    """The reference's global table (``SPEAKERS_STAT_121``: neck-relative, per speaker over their whole dataset),
    each speaker divided by the shoulder width of its own mean pose."""
    try:
        table = json.loads(Path(stats_path).read_text())["SPEAKERS_STAT_121"]
    except (OSError, ValueError, KeyError) as exc:
        raise DataError(f"{stats_path}: no global speaker statistics table: {exc}") from exc
    names, means, stds = [], [], []
    for name, entry in table.items():
        mean = np.asarray(entry["mean"], np.float64).reshape(2, 121).T
        std = np.asarray(entry["std"], np.float64).reshape(2, 121).T
        sw = float(np.linalg.norm(mean[R_SHOULDER] - mean[L_SHOULDER]))
        names.append(name)
        means.append(mean / sw)
        stds.append(std / sw)
    return SpeakerRanges(tuple(names), np.stack(means), np.stack(stds))


@dataclass(frozen=True)
class Check:
    """One calibration criterion: the measured ``value`` must lie in ``[low, high]``."""

    name: str
    value: float
    low: float
    high: float

    @property
    def ok(self) -> bool:
        return bool(self.low <= self.value <= self.high)


def _fmt(value: float, pct: bool) -> str:
    return f"{100 * value:.1f} %" if pct else f"{value:.2g}"


@dataclass(frozen=True)
class CalibrationReport:
    """The measured statistics and every check against the targets and the real speakers."""

    stats: MotionStats
    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def markdown(self) -> str:
        """The checks as a Markdown table (percent of the shoulder width for lengths)."""
        lines = ["| criterion | measured | allowed | |", "|---|---:|---:|---|"]
        for c in self.checks:
            pct = not (c.name.startswith("velocity power") or c.name.startswith("limb"))
            lines.append(f"| {c.name} | {_fmt(c.value, pct)} | {_fmt(c.low, pct)} – {_fmt(c.high, pct)} | "
                         f"{'ok' if c.ok else '**out**'} |")
        return "\n".join(lines) + "\n"


def calibrate(points: np.ndarray | Sequence[np.ndarray], fps: float = 15.0,
              ranges: SpeakerRanges | None = None) -> CalibrationReport:
    """Measure ``(T, 121, 2)`` neck-relative keypoints (or a list of recordings) and check them.

    Checks: within-window wrist std and wrist speed in :data:`TARGETS`; the velocity power above 4 Hz; every
    arm segment's length spread; the whole-recording wrist std of each wrist inside the real speakers' range for
    that axis (the lowest to the highest wrist of the nine speakers); each body point's mean within
    :data:`MEAN_MARGIN` of the real range and its std within :data:`STD_FACTOR` of it.
    """
    stats = motion_stats(points, fps)
    ranges = ranges or real_speaker_ranges()
    checks = [Check("within-4 s wrist std", stats.window_std, *TARGETS["window_std"]),
              Check("wrist speed per frame", stats.speed, *TARGETS["speed"]),
              Check("velocity power above 4 Hz", stats.high_share, *TARGETS["high_share"]),
              Check("limb length spread (max)", max(stats.limb_spread.values()), *TARGETS["limb_spread"])]
    real_whole = ranges.whole_wrist_std()  # (S, 2 wrists, 2 axes)
    for a, axis in enumerate("xy"):
        lo, hi = float(real_whole[:, :, a].min()), float(real_whole[:, :, a].max())
        for h, hand in enumerate(("right", "left")):
            checks.append(Check(f"whole-recording {hand} wrist std {axis}", float(stats.whole_std[h, a]), lo, hi))
    for idx, name in BODY_POINTS.items():
        for a, axis in enumerate("xy"):
            m, s = ranges.mean[:, idx, a], ranges.std[:, idx, a]
            checks.append(Check(f"{name} mean {axis}", float(stats.mean[idx, a]), float(m.min()) - MEAN_MARGIN,
                                float(m.max()) + MEAN_MARGIN))
            checks.append(Check(f"{name} std {axis}", float(stats.std[idx, a]), STD_FACTOR[0] * float(s.min()),
                                STD_FACTOR[1] * float(s.max())))
    return CalibrationReport(stats, tuple(checks))


__all__ = ["BODY_POINTS", "TARGETS", "CalibrationReport", "Check", "SpeakerRanges", "calibrate",
           "real_speaker_ranges"]
