"""Processes sharing one batch compute the single-process gradient; the CPU launcher's choices.

The two "ranks" run in two threads of this process with a reducer that sums over them
(what Gloo's all-reduce does between processes), so the test needs no process start-up.
"""

from __future__ import annotations

import threading
from typing import Dict, List, Optional

import numpy as np
import pytest
import torch

from cornerpoint3d.engine.api import TrainRequest, local_process_count
from cornerpoint3d.engine.local_launch import processes_for_batch
from cornerpoint3d.errors import InputError
from cornerpoint3d.models.batch import VoxelBatch
from cornerpoint3d.models.build import build_detector
from cornerpoint3d.models.shared_batch import SharedBatchNorm, convert_to_shared_batchnorm, shared_batch
from cornerpoint3d.models.spconv_compat import sparse_conv_backend

from test_models_detector import GRID, make_batch, synthetic_frame, tiny_config


class ThreadSum:
    """Sums a tensor over ``n`` threads (thread ``r`` sets ``rank = r`` first), in rank order."""

    def __init__(self, n: int):
        self.n = n
        self.barrier = threading.Barrier(n)
        self.slots: List[torch.Tensor] = [torch.zeros(0)] * n
        self.local = threading.local()

    def __call__(self, value: torch.Tensor) -> torch.Tensor:
        self.slots[self.local.rank] = value.detach().clone()
        self.barrier.wait()
        total = self.slots[0].clone()
        for other in self.slots[1:]:
            total += other
        self.barrier.wait()
        return total


def _gradients(model: torch.nn.Module, batch: VoxelBatch, scale: float) -> Dict[str, torch.Tensor]:
    model.zero_grad(set_to_none=True)
    (model(batch)["loss"] * scale).backward()
    return {k: p.grad.detach().clone() for k, p in model.named_parameters() if p.grad is not None}


@pytest.mark.parametrize("name,msgm", [("centerpoint", False), ("cornerpoint3d", True)])
def test_two_ranks_sharing_a_batch_give_the_single_process_gradient(name, msgm):
    """The shared BatchNorm and loss normalisation make two half batches one batch.

    Both sides run spconv's CPU loop: with the fused kernels (whose own agreement with spconv
    is tested in test_fused_sparse_conv.py) the whole and the split batch round differently,
    and a few gradient entries of CornerPoint3D's head then move by about 1 % while the loss
    agrees to 2e-7 (the L1 regression loss and the clamped sigmoid are not smooth: an input
    within rounding of a kink changes its gradient), more than this test's 1e-3 tolerance
    for what it checks."""
    with sparse_conv_backend("spconv"):
        _check_shared_batch_gradient(name, msgm)


def _check_shared_batch_gradient(name: str, msgm: bool) -> None:
    torch.set_num_threads(1)
    rng = np.random.default_rng(3)
    frames = [synthetic_frame(rng, 3), synthetic_frame(rng, 2)]
    torch.manual_seed(0)
    model = convert_to_shared_batchnorm(build_detector(tiny_config(name, msgm), ["Car"], GRID))
    assert any(isinstance(m, SharedBatchNorm) for m in model.modules())
    model.train()
    whole = _gradients(model, make_batch(frames), 1.0)  # no shared_batch: plain BatchNorm over both frames
    stats_whole = {k: v.clone() for k, v in model.state_dict().items() if "running" in k}

    reducer = ThreadSum(2)
    parts: List[Dict[str, torch.Tensor]] = [{}, {}]
    models = [model, convert_to_shared_batchnorm(build_detector(tiny_config(name, msgm), ["Car"], GRID))]
    models[1].load_state_dict(model.state_dict())
    for m in models:  # the same running statistics as before the whole-batch step
        for k, v in m.named_buffers():
            if "running_mean" in k:
                v.zero_()
            elif "running_var" in k:
                v.fill_(1.0)
            elif "num_batches_tracked" in k:
                v.zero_()
        m.train()
    errors: List[BaseException] = []

    def rank(r: int) -> None:
        try:
            torch.set_num_threads(1)
            reducer.local.rank = r
            parts[r] = _gradients(models[r], make_batch([frames[r]]), 2.0)  # the trainer's world-size scale
        except BaseException as e:  # noqa: BLE001 - re-raised in the test thread
            errors.append(e)
            reducer.barrier.abort()

    with shared_batch(reducer):
        threads = [threading.Thread(target=rank, args=(r,)) for r in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
    assert not errors, errors
    assert whole.keys() == parts[0].keys() == parts[1].keys()
    scale = max(float(g.abs().max()) for g in whole.values())
    for k, g in whole.items():
        averaged = (parts[0][k] + parts[1][k]) / 2  # what DDP's all-reduce gives every rank
        assert torch.allclose(averaged, g, rtol=1e-3, atol=1e-5 * scale), k
    for k, v in stats_whole.items():  # running statistics: those of the whole batch, on both ranks
        for m in models:
            assert torch.allclose(m.state_dict()[k].float(), v.float(), rtol=1e-3, atol=1e-5), k


def _shared_norm_on_ranks(inputs: List[torch.Tensor], loss_weights: Optional[List[torch.Tensor]] = None):
    """Run one SharedBatchNorm1d step per rank (threads) on ``inputs[r]``, the loss
    ``sum(y * loss_weights[r])`` (default: ``y`` times 1, 2, 3 per channel); outputs, grads, modules."""
    norms = [convert_to_shared_batchnorm(torch.nn.Sequential(torch.nn.BatchNorm1d(3)))[0].train() for _ in inputs]
    reducer, outs, grads, errors = ThreadSum(len(inputs)), [None] * len(inputs), [None] * len(inputs), []

    def rank(r: int) -> None:
        try:
            reducer.local.rank = r
            x = inputs[r].clone().requires_grad_(True)
            y = norms[r](x)
            (y * (torch.arange(1.0, 4.0) if loss_weights is None else loss_weights[r])).sum().backward()
            outs[r], grads[r] = y.detach(), x.grad
        except BaseException as e:  # noqa: BLE001 - re-raised in the test thread
            errors.append(e)
            reducer.barrier.abort()

    with shared_batch(reducer):
        threads = [threading.Thread(target=rank, args=(r,)) for r in range(len(inputs))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
    assert not errors, errors
    return outs, grads, norms


def test_a_rank_without_rows_takes_part_in_the_shared_batch():
    """A process whose frames give no row (an EdgeHead step without RoI there): the other
    process's rows are the whole batch, and the empty one gets an empty, finite result."""
    x = torch.randn(5, 3, generator=torch.Generator().manual_seed(0))
    outs, grads, norms = _shared_norm_on_ranks([x, x[:0]])
    alone = torch.nn.BatchNorm1d(3).train()  # the same fresh parameters and statistics
    xa = x.clone().requires_grad_(True)
    ya = alone(xa)
    (ya * torch.arange(1.0, 4.0)).sum().backward()
    assert torch.allclose(outs[0], ya.detach(), atol=1e-5) and torch.allclose(grads[0], xa.grad, atol=1e-5)
    assert outs[1].shape == (0, 3) and grads[1].shape == (0, 3)
    for m in norms:  # both ranks track the whole batch's statistics
        assert torch.allclose(m.running_mean, alone.running_mean, atol=1e-6)
        assert torch.allclose(m.running_var, alone.running_var, atol=1e-5)


def test_a_shared_batch_without_any_row_keeps_the_running_statistics():
    outs, grads, norms = _shared_norm_on_ranks([torch.zeros(0, 3), torch.zeros(0, 3)])
    assert all(o.shape == (0, 3) for o in outs) and all(g.shape == (0, 3) for g in grads)
    for m in norms:  # no NaN from 0 / 0: nothing was seen, so nothing is tracked
        assert torch.equal(m.running_mean, torch.zeros(3)) and torch.equal(m.running_var, torch.ones(3))
        assert int(m.num_batches_tracked) == 0


def test_shared_batchnorm_is_plain_batchnorm_outside_a_shared_batch():
    torch.manual_seed(1)
    plain = torch.nn.BatchNorm2d(4)
    shared = convert_to_shared_batchnorm(torch.nn.Sequential(plain))[0]
    assert isinstance(shared, SharedBatchNorm) and shared.state_dict().keys() == plain.state_dict().keys()
    x = torch.randn(2, 4, 5, 5)
    assert torch.equal(shared(x), torch.nn.BatchNorm2d(4)(x))


@pytest.mark.parametrize("batch,cpus,expected", [(2, 2, 2), (2, 1, 1), (2, 16, 2), (4, 3, 2), (3, 2, 1), (1, 8, 1)])
def test_processes_split_the_batch_evenly(batch, cpus, expected):
    assert processes_for_batch(batch, cpus) == expected


def _args(tmp_path, **kw) -> TrainRequest:
    return TrainRequest(**{"config": "unused.yaml", "out": str(tmp_path / "run"), "device": "cpu", **kw})


def test_train_picks_its_process_count(tmp_path, monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    monkeypatch.setattr("cornerpoint3d.engine.local_launch.usable_cpus", lambda: 2)
    assert local_process_count(_args(tmp_path), 2) == 2
    assert local_process_count(_args(tmp_path, processes="1"), 2) == 1
    with pytest.raises(InputError, match="cannot share"):
        local_process_count(_args(tmp_path, processes="2"), 3)
    monkeypatch.setenv("WORLD_SIZE", "4")  # under torchrun: the launcher's job, not ours
    assert local_process_count(_args(tmp_path), 2) == 1


def test_a_resumed_run_keeps_its_process_count(tmp_path, monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    monkeypatch.setattr("cornerpoint3d.engine.local_launch.usable_cpus", lambda: 2)
    ckpts = tmp_path / "run" / "checkpoints"
    ckpts.mkdir(parents=True)
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory

    stub = {"model": {}, "config": {}, "iteration": 5}
    CheckpointDirectory(ckpts).save({**stub, "data_order": {"world_size": 1, "batch_size": 2}}, 5)
    assert local_process_count(_args(tmp_path), 2) == 1
    CheckpointDirectory(ckpts).save({**stub, "data_order": {"world_size": 2, "batch_size": 1}}, 6)
    assert local_process_count(_args(tmp_path), 2) == 2


def test_shared_memory_sum_adds_in_rank_order_in_chunks(tmp_path):
    from cornerpoint3d.engine import shm_sum

    path = shm_sum.create_file(2)
    try:
        ranks = [shm_sum.SharedMemorySum(path, 2, r) for r in range(2)]
        values = [[torch.tensor([1.5, -2.0], dtype=torch.float32), torch.arange(shm_sum.CAPACITY + 7.0),
                   torch.tensor([3.0], dtype=torch.float64)],
                  [torch.tensor([0.25, 4.0], dtype=torch.float32), torch.ones(shm_sum.CAPACITY + 7),
                   torch.tensor([-1.0], dtype=torch.float64)]]
        out: List[List[torch.Tensor]] = [[], []]

        def rank(r: int) -> None:
            out[r] = [ranks[r](v) for v in values[r]]

        threads = [threading.Thread(target=rank, args=(r,)) for r in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        for r in range(2):
            for got, a, b in zip(out[r], values[0], values[1]):
                assert got.dtype == a.dtype and torch.equal(got, a + b)
    finally:
        path.unlink()


def test_shared_batch_norm_is_exact_for_features_far_from_zero():
    """Channels whose mean is far larger than their spread (a BatchNorm after a ReLU, a biased
    layer): the whole batch's output and input gradient match a float64 reference to what float32
    inputs hold (the statistics are shifted by the running mean: no cancellation in the variance)."""
    g = torch.Generator().manual_seed(4)
    xs = [torch.randn(400, 3, generator=g) * torch.tensor([1.0, 0.5, 2.0]) + torch.tensor([1000.0, -200.0, 0.0])
          for _ in range(2)]
    weights = [torch.randn(400, 3, generator=g) for _ in range(2)]
    outs, grads, _ = _shared_norm_on_ranks(xs, weights)
    x64 = torch.cat(xs).double().requires_grad_(True)
    ref = torch.nn.functional.batch_norm(x64, None, None, training=True, eps=1e-5)
    (ref * torch.cat(weights).double()).sum().backward()
    torch.testing.assert_close(torch.cat(outs).double(), ref.detach(), rtol=0, atol=2e-4)
    torch.testing.assert_close(torch.cat(grads).double(), x64.grad, rtol=0, atol=1e-3 * float(x64.grad.abs().max()))
