"""Deterministic, resumable sample order, sharded over processes.

Each epoch's order is a permutation drawn from a generator seeded with (seed, epoch), so a resumed run
sees the same order; ``set_start`` skips the optimizer steps already done. Training shards interleave:
process r takes positions r, r + N, r + 2N, ... of the permutation, so N processes with batch 1 see at
each step exactly the samples one process accumulating N micro-batches of 1 sees.
"""
from __future__ import annotations

from typing import Iterator, List

import torch
from torch.utils.data import Sampler


class ShardedSampler(Sampler[int]):
    """Sample indices of one process.

    Args:
        size: dataset length; samples_per_step: samples this process uses per optimizer step (batch
            size x accumulation); rank / world_size: this process and their number; shuffle: permute
            each epoch (training) or keep order (validation: every sample once over all processes).
    """

    def __init__(self, size: int, samples_per_step: int = 1, rank: int = 0, world_size: int = 1,
                 shuffle: bool = True, seed: int = 0):
        self.size, self.per_step = int(size), int(samples_per_step)
        self.rank, self.world_size = int(rank), int(world_size)
        self.shuffle, self.seed = shuffle, int(seed)
        self.epoch, self.start_step = 0, 0

    @property
    def steps_per_epoch(self) -> int:
        """Full optimizer steps per epoch (the remainder is dropped, as with ``drop_last``)."""
        return self.size // (self.per_step * self.world_size)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def set_start(self, step: int) -> None:
        """Begin the next iteration after ``step`` optimizer steps of this epoch (training only)."""
        self.start_step = int(step)

    def order(self) -> List[int]:
        """The whole epoch's permutation (all processes)."""
        if not self.shuffle:
            return list(range(self.size))
        g = torch.Generator()
        g.manual_seed(self.seed * 1_000_003 + self.epoch)
        return torch.randperm(self.size, generator=g).tolist()

    def indices(self) -> List[int]:
        order = self.order()
        if not self.shuffle:
            return order[self.rank::self.world_size]
        usable = self.steps_per_epoch * self.per_step * self.world_size
        mine = order[:usable][self.rank::self.world_size]
        return mine[self.start_step * self.per_step:]

    def __iter__(self) -> Iterator[int]:
        return iter(self.indices())

    def __len__(self) -> int:
        return len(self.indices())


__all__ = ["ShardedSampler"]
