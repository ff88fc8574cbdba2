"""The default CPU path (two launched single-thread processes sharing the batch) after a SIGKILL.

``cornerpoint3d train`` on a 2-core CPU is a parent process and two training processes
(:mod:`cornerpoint3d.engine.local_launch`). Here the parent is this file run as a script;
rank 0 SIGKILLs the *parent* in the middle of iteration 8 (after the checkpoints at 3 and
6), the kernel then kills both ranks (``PR_SET_PDEATHSIG``); the same command again must
end with model and optimiser tensors equal, bit for bit, to those of an uninterrupted
two-process run, and both ranks must hold the same weights.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Set, Tuple

import pytest
import torch

from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

HERE = Path(__file__).resolve().parent
TOTAL = 12


def _parent(run_dir: Path, kill_at: int = 0) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(Path(__file__).resolve()), str(run_dir), str(kill_at)],
                            cwd=str(HERE), stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _rank_weights(run_dir: Path, rank: int):
    return torch.load(run_dir / f"rank{rank}.pt", weights_only=True)


def _shared_files() -> Set[Path]:
    """The shared-memory files of launched jobs that exist now."""
    folders = [Path("/dev/shm"), Path(tempfile.gettempdir())]
    return {p for d in folders if d.is_dir() for p in d.glob("cornerpoint3d_sum_*")}


def _no_process_left(run_dir: Path, timeout: float = 20.0) -> bool:
    """Whether every launched rank of the run in ``run_dir`` has exited (they write their pid)."""
    deadline = time.monotonic() + timeout
    pids = [int(p.read_text()) for p in run_dir.glob("rank*.pid")]
    while time.monotonic() < deadline:
        alive = []
        for pid in pids:
            try:
                os.kill(pid, 0)
                alive.append(pid)
            except ProcessLookupError:
                pass
        if not alive:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_sigkill_of_the_launcher_then_rerun_is_bit_identical(tmp_path):
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    before = _shared_files()
    first = _parent(killed, kill_at=8)
    out, err = first.communicate(timeout=300)
    assert first.returncode == -signal.SIGKILL, err.decode()[-2000:]
    assert _no_process_left(killed), "a training process outlived its killed parent"
    assert CheckpointDirectory(killed / CHECKPOINT_DIR).latest().name == "iter_00000006.pt"
    # a job of another test running beside this one (pytest -n 2) may hold its own file for a
    # while; a file the killed job left behind never goes away
    deadline = time.monotonic() + 60
    while _shared_files() - before and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not _shared_files() - before, "the killed job left its shared-memory file"

    for run in (straight, killed):  # uninterrupted; the same command again
        proc = _parent(run)
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err.decode()[-2000:]
    a = load_checkpoint(CheckpointDirectory(straight / CHECKPOINT_DIR).latest())
    b = load_checkpoint(CheckpointDirectory(killed / CHECKPOINT_DIR).latest())
    assert a["iteration"] == b["iteration"] == TOTAL
    assert a["data_order"]["world_size"] == 2 and a["data_order"]["batch_size"] == 1
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    for i, state in a["optimizer"]["state"].items():
        for k, v in state.items():
            assert torch.equal(v, b["optimizer"]["state"][i][k]), (i, k)
    w0, w1 = _rank_weights(killed, 0), _rank_weights(killed, 1)
    assert all(torch.equal(w0[k], w1[k]) for k in w0)  # BatchNorm statistics included: one shared batch


def _train_rank(payload: Tuple[str, int]) -> int:
    """A launched rank: the tiny job of ``test_engine_tiny``, batch 2 shared by the two ranks."""
    sys.path.insert(0, str(HERE))
    from test_engine_tiny import tiny_job

    from cornerpoint3d.engine.distributed import init_distributed, shutdown
    from cornerpoint3d.engine.trainer import run_training

    run_dir, kill_at = Path(payload[0]), payload[1]
    ctx = init_distributed("cpu")
    assert ctx.shares_batch and ctx.world_size == 2 and torch.get_num_threads() == 1
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / f"rank{ctx.rank}.pid").write_text(str(os.getpid()))
    job = tiny_job(iterations=TOTAL, checkpoint_every=3)
    job.train.tensorboard = False
    if kill_at > 0 and ctx.rank == 0:
        calls = [0]

        def _kill_parent_in_forward(module, args):
            calls[0] += 1
            if calls[0] == kill_at:
                os.kill(os.getppid(), signal.SIGKILL)
                time.sleep(30)  # the kernel kills this process with its parent

        job.model.register_forward_pre_hook(_kill_parent_in_forward)
    run_training(job, run_dir, ctx)
    torch.save({k: v.detach().clone() for k, v in job.model.state_dict().items()}, run_dir / f"rank{ctx.rank}.pt")
    shutdown(ctx)
    return 0


if __name__ == "__main__":  # the launcher process of the test
    from cornerpoint3d.engine.local_launch import launch

    sys.exit(launch(2, _train_rank, (sys.argv[1], int(sys.argv[2]))))
