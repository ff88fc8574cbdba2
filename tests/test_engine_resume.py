"""A run killed with SIGKILL resumes from its last checkpoint and ends bit-identical.

The training runs in child processes (this file run as a script), single
threaded on the CPU, on the tiny model and synthetic frames of
``test_engine_tiny``. One child SIGKILLs itself in the middle of iteration 8
(after the checkpoints at iterations 3 and 6 were written), so the kill lands at
the same point however loaded the machine is; the same command is run again and
must finish with model and optimiser tensors equal, bit for bit, to those of an
uninterrupted run.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint
from cornerpoint3d.engine.distributed import DistContext
from cornerpoint3d.engine.trainer import CHECKPOINT_DIR, run_training
from cornerpoint3d.errors import InputError

HERE = Path(__file__).resolve().parent
TOTAL = 12


def _child(run_dir: Path, kill_at: int = 0, seed: int = 7) -> subprocess.Popen:
    """A training child; with ``kill_at`` > 0 it SIGKILLs itself in that forward pass (1-based)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, str(Path(__file__).resolve()), str(run_dir), str(kill_at), str(seed)],
                            cwd=str(HERE), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _finish(proc: subprocess.Popen) -> None:
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err.decode()[-2000:]


def _latest_iteration(run_dir: Path) -> int:
    latest = CheckpointDirectory(run_dir / CHECKPOINT_DIR).latest()
    return -1 if latest is None else int(latest.stem.split("_")[1])


def _assert_same_tensors(a, b, where: str) -> None:
    if isinstance(a, torch.Tensor):
        assert torch.equal(a, b), f"{where} differs"
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same_tensors(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same_tensors(x, y, f"{where}[{i}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


@pytest.mark.slow
def test_sigkill_then_rerun_is_bit_identical_to_an_uninterrupted_run(tmp_path):
    straight, killed = tmp_path / "straight", tmp_path / "killed"
    first = _child(killed, kill_at=8)
    _finish(_child(straight))
    first.communicate(timeout=240)
    assert first.returncode == -signal.SIGKILL
    assert _latest_iteration(killed) == 6

    _finish(_child(killed))  # the same command again
    a = load_checkpoint(CheckpointDirectory(straight / CHECKPOINT_DIR).latest())
    b = load_checkpoint(CheckpointDirectory(killed / CHECKPOINT_DIR).latest())
    assert a["iteration"] == b["iteration"] == TOTAL
    _assert_same_tensors(a["model"], b["model"], "model")
    _assert_same_tensors(a["optimizer"]["state"], b["optimizer"]["state"], "optimizer")
    assert not torch.equal(a["model"]["box.weight"], _initial_weights()), "training changed nothing"

    # the log holds every logged iteration exactly once, as the uninterrupted run's does
    rows_a = list(csv.DictReader(open(straight / "train_log.csv")))
    rows_b = list(csv.DictReader(open(killed / "train_log.csv")))
    assert [r["iteration"] for r in rows_b] == [r["iteration"] for r in rows_a] == [str(i) for i in range(2, 13, 2)]
    assert [r["loss/loss"] for r in rows_b] == [r["loss/loss"] for r in rows_a]
    # only the last keep_checkpoints (2) files are kept
    assert len(CheckpointDirectory(killed / CHECKPOINT_DIR).existing()) == 2


def _initial_weights() -> torch.Tensor:
    from test_engine_tiny import tiny_job

    return tiny_job().model.box.weight.detach().clone()


def test_rerun_of_a_finished_run_does_nothing_and_other_config_is_refused(tmp_path):
    from test_engine_tiny import tiny_job

    torch.set_num_threads(1)
    ctx = DistContext(0, 1, 0, torch.device("cpu"))
    result = run_training(tiny_job(iterations=4, checkpoint_every=2), tmp_path, ctx)
    assert result.iterations == 4
    mtime = result.final_checkpoint.stat().st_mtime_ns
    again = run_training(tiny_job(iterations=4, checkpoint_every=2), tmp_path, ctx)
    assert again.iterations == 4 and again.final_checkpoint.stat().st_mtime_ns == mtime
    with pytest.raises(InputError, match="different config.*train.iterations"):
        run_training(tiny_job(iterations=6, checkpoint_every=2), tmp_path, ctx)


if __name__ == "__main__":  # the child process of the SIGKILL test
    torch.set_num_threads(1)
    sys.path.insert(0, str(HERE))
    from test_engine_tiny import tiny_job

    run_dir, kill_at, seed = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    job = tiny_job(iterations=TOTAL, checkpoint_every=3, seed=seed)
    if kill_at > 0:
        calls = [0]

        def _kill_in_forward(module, args):
            calls[0] += 1
            if calls[0] == kill_at:  # mid-iteration: after the forward began, before the step
                os.kill(os.getpid(), signal.SIGKILL)

        job.model.register_forward_pre_hook(_kill_in_forward)
    run_training(job, run_dir, DistContext(0, 1, 0, torch.device("cpu")))
