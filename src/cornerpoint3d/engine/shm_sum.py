"""A sum over the processes of one machine through shared memory (faster than Gloo for small tensors).

The processes that share one batch (:mod:`cornerpoint3d.engine.local_launch`) sum a few
hundred numbers some fifty times per iteration (BatchNorm statistics forward and backward,
loss normalisers). A Gloo all-reduce of such a tensor takes 0.6-1.4 ms on the 2-core VM;
this one, a few microseconds plus the wait for the slower process.

Layout of the file (one per job, in ``/dev/shm`` where it exists): ``world_size`` int64
generation counters, then two planes of ``world_size x capacity`` float64 slots. Reduction
``k`` of rank ``r`` writes its values into plane ``k % 2``, row ``r``, then sets counter
``r`` to ``k``; when every counter has reached ``k`` each rank adds the rows in rank order
(the same float sum on every rank, so the ranks stay bit-identical). Two planes suffice: a
rank can only write plane ``k % 2`` again in reduction ``k + 2``, after every rank has
published ``k + 1``, i.e. finished reading ``k``. The writes are ordered by x86-64's
store order (total store order); on other CPUs :func:`supported` is False and the job uses
Gloo.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

#: Environment variable naming the shared file of a job (set by the launcher).
SHM_FILE_ENV = "CORNERPOINT3D_SHM_SUM"
#: float64 values per rank and plane; larger tensors are summed in chunks.
CAPACITY = 4096
#: yields before the wait sleeps in 50 us steps. Few: a rank that finished first mostly waits for
#: milliseconds (the frames of a batch differ in size), and a long spin (2,000 yields, 5-10 ms of
#: Python) held a core that the slower rank or a data-loader worker could use; none at all
#: (sleeping at once) made the short waits slower (docs/performance.md).
_SPINS_BEFORE_SLEEP = 20


def supported() -> bool:
    """Whether this CPU orders stores as the protocol needs (x86-64)."""
    return platform.machine().lower() in ("x86_64", "amd64")


def file_size(world_size: int) -> int:
    return 8 * world_size + 8 * 2 * world_size * CAPACITY


def create_file(world_size: int) -> Path:
    """A zeroed shared file for a job of ``world_size`` ranks (the caller removes it)."""
    folder = "/dev/shm" if os.path.isdir("/dev/shm") else None
    fd, name = tempfile.mkstemp(prefix="cornerpoint3d_sum_", dir=folder)
    with os.fdopen(fd, "wb") as f:
        f.truncate(file_size(world_size))
    return Path(name)


class SharedMemorySum:
    """``reducer(t)``: ``t`` summed over the ``world_size`` ranks of the job sharing ``path``."""

    def __init__(self, path: Path, world_size: int, rank: int):
        self.world_size, self.rank = world_size, rank
        self._map = np.memmap(path, dtype=np.uint8, mode="r+", shape=(file_size(world_size),))
        self._gens = self._map[:8 * world_size].view(np.int64)
        self._planes = self._map[8 * world_size:].view(np.float64).reshape(2, world_size, CAPACITY)
        self._gen = int(self._gens[rank])

    def _wait_for(self, gen: int) -> None:
        spins = 0
        while int(self._gens.min()) < gen:
            spins += 1
            if spins < _SPINS_BEFORE_SLEEP:
                os.sched_yield()
            else:
                time.sleep(5e-5)

    def _sum_chunk(self, values: np.ndarray) -> np.ndarray:
        self._gen += 1
        plane = self._planes[self._gen % 2]
        n = values.shape[0]
        plane[self.rank, :n] = values
        self._gens[self.rank] = self._gen
        self._wait_for(self._gen)
        total = plane[0, :n].copy()
        for r in range(1, self.world_size):
            total += plane[r, :n]
        return total

    def __call__(self, value: torch.Tensor) -> torch.Tensor:
        flat = value.detach().reshape(-1).to(torch.float64).numpy()
        parts = [self._sum_chunk(flat[i:i + CAPACITY]) for i in range(0, max(flat.shape[0], 1), CAPACITY)]
        total = np.concatenate(parts)[:flat.shape[0]]
        return torch.from_numpy(total).to(value.dtype).reshape(value.shape)
