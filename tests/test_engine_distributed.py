"""Two Gloo processes on the CPU train a few steps with DDP and end with the same weights."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
import torch
import torch.multiprocessing as mp

from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
from cornerpoint3d.engine.distributed import init_distributed, shutdown
from cornerpoint3d.engine.trainer import CHECKPOINT_DIR, run_training


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker(rank: int, world_size: int, port: int, out_dir: str) -> None:
    from test_engine_tiny import tiny_job

    torch.set_num_threads(1)
    os.environ.update(RANK=str(rank), WORLD_SIZE=str(world_size), LOCAL_RANK=str(rank),
                      MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    ctx = init_distributed("cpu")
    assert (ctx.rank, ctx.world_size, ctx.is_main) == (rank, world_size, rank == 0)
    job = tiny_job(iterations=4, checkpoint_every=2, n_frames=9)
    job.train.tensorboard = False
    run_training(job, Path(out_dir) / "run", ctx)
    torch.save({k: v.detach().clone() for k, v in job.model.state_dict().items()},
               Path(out_dir) / f"rank{rank}.pt")
    shutdown(ctx)


@pytest.mark.slow
def test_two_gloo_ranks_hold_the_same_weights(tmp_path):
    mp.spawn(_worker, args=(2, _free_port(), str(tmp_path)), nprocs=2, join=True)
    w0 = torch.load(tmp_path / "rank0.pt", weights_only=True)
    w1 = torch.load(tmp_path / "rank1.pt", weights_only=True)
    for k in w0:
        if k.endswith(("running_mean", "running_var", "num_batches_tracked")):
            continue  # BatchNorm statistics are per rank unless sync_batchnorm is on
        assert torch.equal(w0[k], w1[k]), k
    ckpt = load_checkpoint(CheckpointDirectory(tmp_path / "run" / CHECKPOINT_DIR).latest())
    assert ckpt["iteration"] == 4 and ckpt["data_order"]["world_size"] == 2
    assert len(ckpt["rng"]) == 2  # one generator state per rank
    from test_engine_tiny import tiny_job

    assert not torch.equal(w0["box.weight"], tiny_job().model.box.weight.detach())
