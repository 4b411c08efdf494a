"""Which template rows a take's seeded draw picks from: the livelier part of a model's table.

A model's table holds one template per training clip, and clips where the speaker rests (the start and end of an
utterance, a pause) give calm templates: a default take that draws one is a character that hardly moves. A model
file may therefore name its **draw rows** (``ModelConfig.draw_rows``): the rows that ``random`` and ``drift``
pick from. Rows named explicitly (``row:I``, ``blend``) may still be any row of the table.

:func:`livelier_rows` orders the rows by the style browser's gesture size (each row's wrist spread on the probe
speech, :mod:`.style_probe` and ``evaluation.style_measures``) and keeps the highest share of them; the default
model keeps its highest third (docs/motion_training.md, round 17, chose that share on validation speech).
"""

from __future__ import annotations

import numpy as np

from ..errors import TemplateError
from ..inference.style_probe import probe_batches
from ..models.sdt import SDTModel
from .style_measures import measure_motion

DEFAULT_SHARE = 1 / 3  # the highest third of the sizes: the style browser's "broad" rows


def row_sizes(model: SDTModel) -> np.ndarray:
    """Every template row's probe gesture size (mean wrist spread, shoulder widths), in row order ``(N,)``."""
    sizes = np.zeros(model.num_templates)
    for part, motion in probe_batches(model):
        sizes[part] = measure_motion(motion)[2]
    return sizes


def upper_share(sizes: np.ndarray, share: float) -> list[int]:
    """The rows whose size lies above the ``1 - share`` quantile of ``sizes`` (all rows when ``share`` is 1),
    ascending; at least 2."""
    sizes = np.asarray(sizes, np.float64)
    if not 0 < share <= 1:
        raise TemplateError(f"the share of rows to draw from must be within (0, 1], got {share}")
    if sizes.ndim != 1 or sizes.size < 2 or not np.isfinite(sizes).all():
        raise TemplateError(f"choosing draw rows needs at least 2 finite row sizes, got {sizes.shape}")
    rows = np.arange(sizes.size) if share == 1 else np.flatnonzero(sizes > np.quantile(sizes, 1 - share))
    if rows.size < 2:
        raise TemplateError(f"the highest {share:.0%} of {sizes.size} rows leaves {rows.size}: too few to draw from")
    return [int(r) for r in rows]


def livelier_rows(model: SDTModel, share: float = DEFAULT_SHARE) -> list[int]:
    """The rows of ``model``'s table with the largest probe gesture sizes, the highest ``share`` of them."""
    if model.num_templates < 2:
        raise TemplateError(f"model {model.config.name!r} has {model.num_templates} template rows: nothing to "
                            "choose from")
    return upper_share(row_sizes(model), share)


__all__ = ["DEFAULT_SHARE", "livelier_rows", "row_sizes", "upper_share"]
