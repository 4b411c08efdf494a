"""``torch`` dataset over one speaker's clips, in the model's normalised, coordinate-major layout.

``clip_index`` is the position of the clip among the **usable** rows of its split, in CSV order (rows that
:func:`~sdt_core.dataset.layout.scan` rejects are left out before counting). SDT-BP template tables and the
pose VAE's code table are indexed by it, so the index CSV and its clips must not change between the runs that share
a table. ``ClipDataset.records[i]`` is the row behind ``clip_index == i``.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Final

import numpy as np
import torch
from torch.utils.data import Dataset

from ..errors import DataError
from ..keypoints import SpeakerStats, from_openpose137, points_to_coords
from .layout import SPLITS, ClipRecord, load_clip, normalise_split, read_stats, scan

logger = logging.getLogger(__name__)

_LISTED: Final = 20  # problems spelled out in the warning; all of them are in ClipDataset.problems


class ClipDataset(Dataset):
    """The clips of one split of ``<root>/<speaker>``.

    Each item is a dict:

    * ``audio``: ``(68266,)`` float32, 16 kHz mono;
    * ``poses``: ``(64, 2, 121)`` float32, normalised with ``stats`` (hierarchical or global), ``[t, 0, k]`` the x
      and ``[t, 1, k]`` the y of point ``k``;
    * ``clip_index``: int, see the module docstring;
    * ``speaker``: str.

    Args:
        root: the folder holding speaker folders.
        speaker: the speaker folder's name.
        split: ``train``, ``dev`` (or ``val``) or ``idle``.
        stats: normalisation statistics; default: the matching entry of ``<root>/<speaker>/stats.json``.
        hierarchical: work in the hierarchical ("parted") space; must agree with ``stats`` when given.
    """

    def __init__(self, root: str | Path, speaker: str, split: str = "train", stats: SpeakerStats | None = None,
                 hierarchical: bool = True) -> None:
        split = normalise_split(split)
        if split not in SPLITS:
            raise DataError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)} (or val)")
        if stats is None:
            stats = read_stats(root, speaker, hierarchical=hierarchical)
        elif stats.hierarchical != hierarchical:
            raise DataError(f"stats are {'hierarchical' if stats.hierarchical else 'global'} but "
                            f"hierarchical={hierarchical} was asked for")
        self.speaker = speaker
        self.split = split
        self.stats = stats
        usable, self.problems = scan(root, speaker, splits=(split,))
        self.records: list[ClipRecord] = usable
        if self.problems:
            listed = "\n".join(f"  {r.where()}: {why}" for r, why in self.problems[:_LISTED])
            more = f"\n  ... and {len(self.problems) - _LISTED} more" if len(self.problems) > _LISTED else ""
            logger.warning("%s/%s: skipping %d unusable clips (%d usable %s clips left):\n%s%s", root, speaker,
                           len(self.problems), len(usable), split, listed, more)

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, index: int) -> dict[str, Any]:
        clip = load_clip(self.records[index])
        points = from_openpose137(np.swapaxes(clip.pose, 1, 2))  # (64, 121, 2) neck-relative px
        poses = points_to_coords(self.stats.normalise(points))  # (64, 2, 121)
        return {"audio": torch.from_numpy(clip.audio), "poses": torch.from_numpy(poses.astype(np.float32)),
                "clip_index": index, "speaker": self.speaker}
