"""Choosing the template of a take: a table row, a seeded random row, a blend of two rows, a vector, N(0, I), or
a style that drifts from row to row within the take.

Written as a small spec string on the command line and in files:
``random`` | ``row:3`` | ``blend:2:5:0.25`` | ``vector:style.npy`` | ``normal`` | ``drift`` | ``drift:HOLD[:EASE]``
(a drift holds each row ~HOLD seconds, 2 by default, and fades to the next over EASE seconds, 1 by default;
see :mod:`.template_drift`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..errors import TemplateError
from .template_drift import DEFAULT_EASE_S, DEFAULT_HOLD_S, TemplateDrift, check_drift, check_pool

Kind = Literal["random", "row", "blend", "vector", "normal", "drift"]
KINDS: tuple[str, ...] = ("random", "row", "blend", "vector", "normal", "drift")


@dataclass(frozen=True)
class TemplateChoice:
    """How to pick the template; the default is a drift that starts at the seed's random row.

    ``weight`` is the share of ``row_b`` in a blend: (1 − w)·row + w·row_b; ``hold_s`` and ``ease_s``: a drift's
    mean hold per row and its cross-fade, in seconds."""

    kind: Kind = "drift"
    row: int | None = None
    row_b: int | None = None
    weight: float = 0.5
    vector_path: str | None = None
    hold_s: float = DEFAULT_HOLD_S
    ease_s: float = DEFAULT_EASE_S

    @classmethod
    def parse(cls, spec: str) -> TemplateChoice:
        """Parse ``random``, ``row:I``, ``blend:I:J:W``, ``vector:FILE``, ``normal`` or ``drift[:HOLD[:EASE]]``."""
        kind, _, rest = spec.strip().partition(":")
        try:
            if kind in ("random", "normal", "drift") and not rest:
                return cls(kind)  # type: ignore[arg-type]
            if kind == "row":
                return cls("row", row=int(rest))
            if kind == "blend":
                i, j, w = rest.split(":")
                return cls("blend", row=int(i), row_b=int(j), weight=float(w))
            if kind == "vector" and rest:
                return cls("vector", vector_path=rest)
            if kind == "drift":
                hold, _, ease = rest.partition(":")
                choice = cls("drift", hold_s=float(hold), ease_s=float(ease) if ease else DEFAULT_EASE_S)
                check_drift(choice.hold_s, choice.ease_s)
                return choice
        except ValueError:
            pass
        raise TemplateError(f"bad template spec {spec!r}; expected one of: random, row:I, blend:I:J:W (0<=W<=1), "
                            "vector:FILE (.npy or text), normal, drift[:HOLD_S[:EASE_S]]")

    def __str__(self) -> str:
        if self.kind == "row":
            return f"row:{self.row}"
        if self.kind == "blend":
            return f"blend:{self.row}:{self.row_b}:{self.weight:g}"
        if self.kind == "vector":
            return f"vector:{self.vector_path}"
        if self.kind == "drift" and (self.hold_s, self.ease_s) != (DEFAULT_HOLD_S, DEFAULT_EASE_S):
            ease = f":{self.ease_s:g}" if self.ease_s != DEFAULT_EASE_S else ""
            return f"drift:{self.hold_s:g}{ease}"
        return self.kind


@dataclass(frozen=True)
class ResolvedTemplate:
    """The vector used for a take, and how it was obtained (kept in the take file). A drifting take's vector is
    its first row; ``drift`` gives the rest."""

    vector: np.ndarray | None  # (C,) float32; None for a model without template input
    description: dict[str, Any]
    drift: TemplateDrift | None = None

    @property
    def plan(self) -> np.ndarray | TemplateDrift | None:
        """What the generation windows take (``window_plan.generate_windows``): the drift, or else the vector."""
        return self.drift if self.drift is not None else self.vector

    def record(self, seconds: float) -> dict[str, Any]:
        """:attr:`description`, with a drift's rows and change times over a take of ``seconds``."""
        return {**self.description, **self.drift.describe(seconds)} if self.drift is not None else self.description


def _check_row(row: int | None, table: np.ndarray) -> int:
    n = table.shape[0]
    if row is None or not 0 <= row < n:
        raise TemplateError(f"template row {row} is out of range: this model's table has {n} rows (0..{n - 1})")
    return row


def _read_vector(path: str, dim: int) -> np.ndarray:
    p = Path(path)
    try:
        vec = np.load(p) if p.suffix == ".npy" else np.loadtxt(p, ndmin=1)
    except (OSError, ValueError) as exc:
        raise TemplateError(f"cannot read template vector {p}: {exc}") from exc
    vec = np.asarray(vec, np.float32).reshape(-1)
    if vec.shape != (dim,):
        raise TemplateError(f"template vector {p} has {vec.size} values; this model takes {dim}")
    if not np.isfinite(vec).all():
        raise TemplateError(f"template vector {p} contains non-finite values")
    return vec


def resolve_template(choice: TemplateChoice, table: np.ndarray | None, dim: int, seed: int,
                     draw_rows: Sequence[int] | None = None) -> ResolvedTemplate:
    """Turn a choice into a vector, deterministically from ``seed``.

    Args:
        table: the model's ``(N, C)`` template table, or None when it has none.
        dim: the template size C the generator takes (0: no template input).
        draw_rows: the rows a seeded draw (``random``, ``drift``) picks from (``ModelConfig.draw_rows``); None:
            every row. Rows named by ``row`` and ``blend`` may be any row of the table.
    """
    desc: dict[str, Any] = {"spec": str(choice), "seed": seed}
    if dim == 0:
        return ResolvedTemplate(None, {**desc, "note": "model without template input"})
    rng = np.random.default_rng(seed)
    if choice.kind == "normal":
        return ResolvedTemplate(rng.standard_normal(dim).astype(np.float32), desc)
    if choice.kind == "vector":
        return ResolvedTemplate(_read_vector(choice.vector_path or "", dim), desc)
    if table is None or table.shape[0] == 0:
        raise TemplateError(f"template {choice} needs the model's template table, and this model has none; "
                            "use 'normal' or 'vector:FILE'")
    table = np.asarray(table, np.float32)
    pool = check_pool(None if draw_rows is None else list(draw_rows), table.shape[0])
    if draw_rows is not None and choice.kind in ("random", "drift"):
        desc["drawn_from"] = f"{pool.size} of {table.shape[0]} rows"
    if choice.kind == "drift" and pool.size == 1:  # nothing to drift to
        row = int(pool[0])
        return ResolvedTemplate(table[row].copy(), {**desc, "row": row, "note": "one row to draw from: no drift"})
    if choice.kind == "drift":
        drift = TemplateDrift(table, seed, choice.hold_s, choice.ease_s, pool)
        return ResolvedTemplate(table[drift.rows[0]].copy(), desc, drift)
    if choice.kind == "random":
        row = int(pool[rng.integers(pool.size)])
        return ResolvedTemplate(table[row].copy(), {**desc, "row": row})
    if choice.kind == "row":
        return ResolvedTemplate(table[_check_row(choice.row, table)].copy(), desc)
    if not 0.0 <= choice.weight <= 1.0:
        raise TemplateError(f"blend weight must be within [0, 1], got {choice.weight}")
    a, b = table[_check_row(choice.row, table)], table[_check_row(choice.row_b, table)]
    return ResolvedTemplate(((1 - choice.weight) * a + choice.weight * b).astype(np.float32), desc)
