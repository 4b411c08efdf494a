"""A deterministic batch sampler whose global batches do not depend on the number of processes.

Epoch ``e`` shuffles the clips with a generator seeded from ``(seed, e)``; global batch ``b`` is the slice
``[b·B, (b+1)·B)`` of that order, and process ``r`` of ``W`` takes its ``r``-th share of ``B / W`` clips. One
process and two see the same global batches, which is what makes their runs match, and skipping the first ``k``
batches resumes an epoch exactly.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from torch.utils.data import Sampler


def epoch_seed(seed: int, epoch: int) -> int:
    return (seed * 1_000_003 + epoch) % (2**63)


class GlobalBatchSampler(Sampler[list[int]]):
    """Yields this process's share of each full global batch (the last partial batch is dropped)."""

    def __init__(self, num_items: int, batch_size: int, *, seed: int = 0, rank: int = 0, world_size: int = 1,
                 shuffle: bool = True) -> None:
        if batch_size % world_size:
            raise ValueError(f"batch size {batch_size} must be divisible by the number of processes {world_size}")
        if num_items < batch_size and shuffle:
            raise ValueError(f"{num_items} clips are fewer than one batch of {batch_size}")
        self.num_items, self.batch_size, self.seed = num_items, batch_size, seed
        self.rank, self.world_size, self.shuffle = rank, world_size, shuffle
        self.epoch = 0
        self.skip = 0

    def set_epoch(self, epoch: int, skip_batches: int = 0) -> None:
        self.epoch, self.skip = epoch, skip_batches

    def __len__(self) -> int:
        return self.num_items // self.batch_size - self.skip

    def __iter__(self) -> Iterator[list[int]]:
        if self.shuffle:
            g = torch.Generator().manual_seed(epoch_seed(self.seed, self.epoch))
            order = torch.randperm(self.num_items, generator=g).tolist()
        else:
            order = list(range(self.num_items))
        share = self.batch_size // self.world_size
        for b in range(self.skip, self.num_items // self.batch_size):
            batch = order[b * self.batch_size : (b + 1) * self.batch_size]
            yield batch[self.rank * share : (self.rank + 1) * share]
