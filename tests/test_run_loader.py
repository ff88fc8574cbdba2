"""The training loader: one set of workers for the whole run, the same batches as epoch by epoch."""

from __future__ import annotations

import os

import pytest

from cornerpoint3d.engine.data_order import DataOrder, RunBatches
from cornerpoint3d.engine.samples import FrameSamples
from cornerpoint3d.engine.trainer import _run_loader
from test_engine_tiny import synthetic_frames, tiny_samples


def test_run_batches_are_the_epochs_batches_from_the_start_iteration_on():
    order = DataOrder(11, 2, seed=3, world_size=2, rank=1)  # 3 batches per epoch
    epoch_by_epoch = [keys for epoch in range(7) for keys in order.batch_keys(epoch)]
    for start, stop in [(0, 21), (4, 17), (5, 6), (9, 9)]:
        got = list(RunBatches(order, start, stop))
        assert got == epoch_by_epoch[start:stop]
        assert len(RunBatches(order, start, stop)) == stop - start
    with pytest.raises(ValueError):
        RunBatches(order, 5, 4)


def _frame_with_worker_pid(frame, _rng):
    return frame.with_(frame_id=str(os.getpid()))


def test_one_worker_serves_every_epoch_of_a_run():
    base = tiny_samples(5)
    samples = FrameSamples(synthetic_frames(5), _frame_with_worker_pid, base.voxelizer, ["Car"], seed=0)
    order = DataOrder(len(samples), 2, seed=0)  # 3 batches per epoch: 12 iterations are 4 epochs
    pids = [pid for collated in _run_loader(samples, order, 1, 13, num_workers=1, pin_memory=False)
            for pid in collated.batch.frame_ids]
    assert len(pids) == sum(len(k) for k in RunBatches(order, 1, 13))
    assert len(set(pids)) == 1 and pids[0] != str(os.getpid())
