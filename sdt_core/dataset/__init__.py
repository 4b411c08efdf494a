"""Training data: the S2G/SDT folder layout (``layout``), raw videos -> clips (``prepare``), the torch dataset.

``ClipDataset`` lives in ``torch_data`` and is imported on first use, so reading or preparing data never loads torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .layout import (
    CLIP_SAMPLES,
    INDEX_NAME,
    LEGACY_INDEX_NAME,
    NUM_FRAMES,
    SPLITS,
    STATS_NAME,
    Clip,
    ClipRecord,
    ScanResult,
    clip_filename,
    index_path,
    load_clip,
    read_index,
    read_stats,
    scan,
    write_clip,
    write_index,
    write_stats,
)
from .prepare import PrepareConfig, PrepareReport, VideoReport, prepare_speaker

if TYPE_CHECKING:
    from .torch_data import ClipDataset

__all__ = ["CLIP_SAMPLES", "INDEX_NAME", "LEGACY_INDEX_NAME", "NUM_FRAMES", "SPLITS", "STATS_NAME", "Clip",
           "ClipDataset", "ClipRecord", "PrepareConfig", "PrepareReport", "ScanResult", "VideoReport",
           "clip_filename", "index_path", "load_clip", "prepare_speaker", "read_index", "read_stats", "scan",
           "write_clip", "write_index", "write_stats"]


def __getattr__(name: str) -> object:
    if name == "ClipDataset":
        from .torch_data import ClipDataset

        return ClipDataset
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
