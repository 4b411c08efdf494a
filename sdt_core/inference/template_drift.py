"""A style that shifts within a take: the template moves from one table row to the next every few seconds.

Real speakers do not hold one gesture style through a recording: they shift their posture, change their rest pose
and open a new gesture unit after a pause. A template fixed for a whole take cannot show that; a *drifting* take
holds a template row for ``hold`` seconds (each hold varied by ±30 %, so the changes do not fall on a metronome)
and cross-fades to the next row over ``ease`` seconds. This module draws the rows and the change times;
``window_plan.generate_drifting`` generates each row's stretch and joins them, for both engines.

Everything follows from the seed: the first row is the row a ``random`` take of the same seed draws, each later
row differs from the one before it, and the hold lengths are drawn from the same generator, so a take replays
exactly from its spec and seed, however long it is and however it is cut into windows. The rows are drawn from the
model's draw rows (``ModelConfig.draw_rows``, the default model's livelier third of its table) when it names them,
else from the whole table.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import TemplateError

HOLD_JITTER = 0.3  # each hold lasts hold · U(1 − 0.3, 1 + 0.3) seconds
MIN_HOLD_S = 1.0
MAX_HOLD_S = 10.0  # a stretch (hold, fade and context) then stays within one 24 s generation window
DEFAULT_HOLD_S = 2.0  # chosen on validation speech by the rule of docs/motion_training.md round 11 (again in round 19)
DEFAULT_EASE_S = 1.0


def check_drift(hold_s: float, ease_s: float) -> None:
    """TemplateError unless 1 s ≤ ``hold_s`` ≤ 10 s and 0 ≤ ``ease_s`` ≤ the shortest hold (so fades never
    overlap)."""
    if not (np.isfinite(hold_s) and MIN_HOLD_S <= hold_s <= MAX_HOLD_S):
        raise TemplateError(f"a drifting template holds each row for {MIN_HOLD_S:g} to {MAX_HOLD_S:g} s, got "
                            f"{hold_s:g} s")
    shortest = hold_s * (1 - HOLD_JITTER)
    if not (np.isfinite(ease_s) and 0 <= ease_s <= shortest):
        raise TemplateError(f"the cross-fade between rows must be within 0..{shortest:g} s (the shortest hold of "
                            f"a {hold_s:g} s drift), got {ease_s:g} s")


@dataclass
class TemplateDrift:
    """The rows and change times of a drifting take, drawn lazily from ``seed`` as far as a take needs them.

    Attributes:
        table: the model's ``(N, C)`` template table (N ≥ 2).
        seed: the take's seed; ``rows[0]`` is the row ``random`` draws from it.
        hold_s, ease_s: mean hold per row and cross-fade length, in seconds.
        pool: the rows to draw from (at least 2, distinct, each within the table); None: every row of the table.
    """

    table: np.ndarray
    seed: int
    hold_s: float = DEFAULT_HOLD_S
    ease_s: float = DEFAULT_EASE_S
    pool: np.ndarray | None = None
    rows: list[int] = field(default_factory=list, init=False)
    changes_s: list[float] = field(default_factory=list, init=False)  # changes_s[k]: when rows[k + 1] takes over

    def __post_init__(self) -> None:
        check_drift(self.hold_s, self.ease_s)
        self.table = np.asarray(self.table, np.float32)
        if self.table.ndim != 2 or self.table.shape[0] < 2:
            raise TemplateError(f"a drifting template needs a table of at least 2 rows, this model has "
                                f"{self.table.shape[0] if self.table.ndim == 2 else 0}")
        self._pool = check_pool(self.pool, self.table.shape[0])
        if self._pool.size < 2:
            raise TemplateError(f"a drifting template needs at least 2 rows to draw from, got {self._pool.size}")
        self._rng = np.random.default_rng(self.seed)
        self._at = int(self._rng.integers(self._pool.size))  # position in the pool of the row 'random' draws
        self.rows.append(int(self._pool[self._at]))

    def _extend_to(self, seconds: float) -> None:
        """Draw rows and changes until the last change lies beyond ``seconds``."""
        pool = self._pool
        n = pool.size
        while not self.changes_s or self.changes_s[-1] <= seconds:
            last = self.changes_s[-1] if self.changes_s else 0.0
            hold = self.hold_s * (1 + HOLD_JITTER * (2 * float(self._rng.random()) - 1))
            self.changes_s.append(last + hold)
            self._at = (self._at + 1 + int(self._rng.integers(n - 1))) % n  # never the same row twice
            self.rows.append(int(pool[self._at]))

    def _draw_changes(self, count: int) -> None:
        """Draw until ``count`` changes (and so ``count + 1`` rows) are known."""
        while len(self.changes_s) < count:
            self._extend_to(self.changes_s[-1] if self.changes_s else 0.0)

    def change_frame(self, k: int, fps: float) -> int:
        """The frame at which row ``k + 1`` takes over from row ``k`` (the middle of their fade)."""
        self._draw_changes(k + 1)
        return round(self.changes_s[k] * fps)

    def row_vector(self, k: int) -> np.ndarray:
        """The template of the take's ``k``-th row, ``(C,)``."""
        self._draw_changes(k)
        return self.table[self.rows[k]]

    def describe(self, seconds: float) -> dict[str, object]:
        """The rows and change times (s) over the first ``seconds``, for the take's record."""
        self._extend_to(seconds)
        used = int(np.searchsorted(np.asarray(self.changes_s), seconds, side="right")) + 1
        return {"rows": self.rows[:used], "changes_s": [round(c, 3) for c in self.changes_s[:used - 1]],
                "hold_s": self.hold_s, "ease_s": self.ease_s}


def check_pool(pool: object, rows: int) -> np.ndarray:
    """The rows a seeded draw picks from, as an int array: ``pool`` checked against a table of ``rows`` rows
    (distinct, each within it, at least one), or every row when ``pool`` is None."""
    if pool is None:
        return np.arange(rows)
    arr = np.asarray(pool)
    if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        raise TemplateError(f"the rows to draw templates from must be a non-empty list of row numbers, got {pool!r}")
    if arr.min() < 0 or arr.max() >= rows:
        raise TemplateError(f"the rows to draw templates from must lie in 0..{rows - 1}, got {arr.min()}..{arr.max()}")
    if np.unique(arr).size != arr.size:
        raise TemplateError("the rows to draw templates from name a row twice")
    return arr.astype(np.int64)


def drift_row_at(record: dict, seconds: float) -> int | None:
    """The row a drifting take's record (:meth:`TemplateDrift.describe`: ``rows``, ``changes_s``) holds at
    ``seconds`` into the take; past the middle of a fade it is the row faded to. None when the record is not a
    drift's (no rows, or rows and changes that do not fit together)."""
    rows, changes = record.get("rows"), record.get("changes_s")
    if not (isinstance(rows, list) and isinstance(changes, list) and rows and len(changes) == len(rows) - 1
            and all(isinstance(r, int) for r in rows)):
        return None
    return rows[int(np.searchsorted(np.asarray(changes, np.float64), seconds, side="right"))]


__all__ = ["DEFAULT_EASE_S", "DEFAULT_HOLD_S", "HOLD_JITTER", "MAX_HOLD_S", "MIN_HOLD_S", "TemplateDrift",
           "check_drift", "check_pool", "drift_row_at"]
