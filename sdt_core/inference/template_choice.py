"""Choosing the template of a take: a table row, a seeded random row, a blend of two rows, a vector, or N(0, I).

Written as a small spec string on the command line and in files:
``random`` | ``row:3`` | ``blend:2:5:0.25`` | ``vector:style.npy`` | ``normal``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..errors import TemplateError

Kind = Literal["random", "row", "blend", "vector", "normal"]
KINDS: tuple[str, ...] = ("random", "row", "blend", "vector", "normal")


@dataclass(frozen=True)
class TemplateChoice:
    """How to pick the template. ``weight`` is the share of ``row_b`` in a blend: (1 − w)·row + w·row_b."""

    kind: Kind = "random"
    row: int | None = None
    row_b: int | None = None
    weight: float = 0.5
    vector_path: str | None = None

    @classmethod
    def parse(cls, spec: str) -> TemplateChoice:
        """Parse ``random``, ``row:I``, ``blend:I:J:W``, ``vector:FILE`` or ``normal``."""
        kind, _, rest = spec.strip().partition(":")
        try:
            if kind in ("random", "normal") and not rest:
                return cls(kind)  # type: ignore[arg-type]
            if kind == "row":
                return cls("row", row=int(rest))
            if kind == "blend":
                i, j, w = rest.split(":")
                return cls("blend", row=int(i), row_b=int(j), weight=float(w))
            if kind == "vector" and rest:
                return cls("vector", vector_path=rest)
        except ValueError:
            pass
        raise TemplateError(f"bad template spec {spec!r}; expected one of: random, row:I, blend:I:J:W (0<=W<=1), "
                            "vector:FILE (.npy or text), normal")

    def __str__(self) -> str:
        if self.kind == "row":
            return f"row:{self.row}"
        if self.kind == "blend":
            return f"blend:{self.row}:{self.row_b}:{self.weight:g}"
        if self.kind == "vector":
            return f"vector:{self.vector_path}"
        return self.kind


@dataclass(frozen=True)
class ResolvedTemplate:
    """The vector used for a take, and how it was obtained (kept in the take file)."""

    vector: np.ndarray | None  # (C,) float32; None for a model without template input
    description: dict[str, Any]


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


def resolve_template(choice: TemplateChoice, table: np.ndarray | None, dim: int, seed: int) -> ResolvedTemplate:
    """Turn a choice into a vector, deterministically from ``seed``.

    Args:
        table: the model's ``(N, C)`` template table, or None when it has none.
        dim: the template size C the generator takes (0: no template input).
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
    if choice.kind == "random":
        row = int(rng.integers(table.shape[0]))
        return ResolvedTemplate(table[row].copy(), {**desc, "row": row})
    if choice.kind == "row":
        return ResolvedTemplate(table[_check_row(choice.row, table)].copy(), desc)
    if not 0.0 <= choice.weight <= 1.0:
        raise TemplateError(f"blend weight must be within [0, 1], got {choice.weight}")
    a, b = table[_check_row(choice.row, table)], table[_check_row(choice.row_b, table)]
    return ResolvedTemplate(((1 - choice.weight) * a + choice.weight * b).astype(np.float32), desc)
