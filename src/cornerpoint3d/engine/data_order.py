"""Deterministic, resumable, shardable order of training samples.

Epoch ``e`` visits a permutation of the dataset drawn from ``(seed, e)`` alone,
so iteration ``k`` always sees the same frames, whether the run was resumed or
not. With ``world_size`` ranks the permutation is padded (by wrapping around) to
a multiple of ``world_size`` and rank ``r`` takes every ``world_size``-th entry
from ``r``, like ``torch.utils.data.DistributedSampler``; every rank therefore
has the same number of batches per epoch and the ranks stay in step.

Random streams: numbers are drawn from ``numpy.random.default_rng`` seeded
with ``[seed, stream, ...]`` so the order and the per-sample augmentation never
share a stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Iterator, List, Tuple

import numpy as np

ORDER_STREAM = 0
AUGMENTATION_STREAM = 1

#: A training sample key: (epoch, dataset index).
SampleKey = Tuple[int, int]


def augmentation_rng(seed: int, epoch: int, index: int) -> np.random.Generator:
    """The generator that augments dataset frame ``index`` in ``epoch`` (independent of order and rank)."""
    return np.random.default_rng([seed, AUGMENTATION_STREAM, epoch, index])


@dataclass(frozen=True)
class DataOrder:
    """Which dataset indices rank ``rank`` trains on, batch by batch, epoch by epoch."""

    dataset_size: int
    batch_size: int
    seed: int
    world_size: int = 1
    rank: int = 0
    shuffle: bool = True

    def __post_init__(self) -> None:
        if self.dataset_size < 1:
            raise ValueError("the training set is empty")
        if self.batch_size < 1:
            raise ValueError(f"batch size must be >= 1, got {self.batch_size}")
        if not 0 <= self.rank < self.world_size:
            raise ValueError(f"rank {self.rank} outside world size {self.world_size}")

    @property
    def samples_per_rank(self) -> int:
        return math.ceil(self.dataset_size / self.world_size)

    @property
    def batches_per_epoch(self) -> int:
        """Iterations per epoch (the last batch of an epoch may be smaller)."""
        return math.ceil(self.samples_per_rank / self.batch_size)

    def epoch_indices(self, epoch: int) -> np.ndarray:
        """``(samples_per_rank,)`` int64 dataset indices of this rank in ``epoch``, in visiting order."""
        if self.shuffle:
            order = np.random.default_rng([self.seed, ORDER_STREAM, epoch]).permutation(self.dataset_size)
        else:
            order = np.arange(self.dataset_size)
        total = self.samples_per_rank * self.world_size
        padded = np.resize(order, total)  # wraps around, as DistributedSampler pads
        return padded[self.rank::self.world_size].astype(np.int64)

    def batch_keys(self, epoch: int, start_batch: int = 0) -> List[List[SampleKey]]:
        """The batches of ``epoch`` from batch ``start_batch`` on, as lists of sample keys."""
        idx = self.epoch_indices(epoch)
        out = []
        for b in range(start_batch, self.batches_per_epoch):
            chunk = idx[b * self.batch_size:(b + 1) * self.batch_size]
            out.append([(epoch, int(i)) for i in chunk])
        return out

    def position(self, iteration: int) -> Tuple[int, int]:
        """``(epoch, batch within epoch)`` of 0-based global iteration ``iteration``."""
        return divmod(iteration, self.batches_per_epoch)

    def state_dict(self) -> Dict[str, Any]:
        """What must be equal for a resumed run to see the same data (rank excluded)."""
        return {"dataset_size": self.dataset_size, "batch_size": self.batch_size, "seed": self.seed,
                "world_size": self.world_size, "shuffle": self.shuffle}


class RunBatches:
    """The batches of sample keys of iterations ``start`` to ``stop - 1``, across epochs (a DataLoader
    ``batch_sampler``): one loader, and so one set of workers, serves a whole run instead of one
    per epoch. Each epoch's order is drawn when the sampler reaches it."""

    def __init__(self, order: DataOrder, start: int, stop: int):
        if not 0 <= start <= stop:
            raise ValueError(f"iterations {start}..{stop} are not a range")
        self.order, self.start, self.stop = order, start, stop

    def __iter__(self) -> Iterator[List[SampleKey]]:
        iteration = self.start
        while iteration < self.stop:
            epoch, batch = self.order.position(iteration)
            for keys in self.order.batch_keys(epoch, batch)[:self.stop - iteration]:
                yield keys
                iteration += 1

    def __len__(self) -> int:
        return self.stop - self.start
