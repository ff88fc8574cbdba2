"""No orphans: a SIGKILL of ``train --processes 2`` or of ``test`` ends every process of the
job within a few seconds (launched ranks, data-loader workers, multiprocessing's resource tracker)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cornerpoint3d.sim.generate import generate

from run_fixtures import process_group, tiny_config, tiny_sets

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "cornerpoint3d"]
#: How long a process of a killed job may outlive it.
GRACE_S = 4.0


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    return tiny_sets(tmp_path_factory.mktemp("data"))


def _kill_when_workers_run(args, workers_below: int, tmp_path: Path) -> list:
    """Start ``cornerpoint3d ARGS`` in its own process group, SIGKILL its main process once the
    group holds at least ``workers_below`` processes besides it, and return who is left after
    :data:`GRACE_S` seconds (every survivor is then killed)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    main = subprocess.Popen(CLI + args, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)
    try:
        deadline = time.monotonic() + 240
        while len(process_group(main.pid)) - 1 < workers_below:
            assert main.poll() is None, "the command ended before its workers started"
            assert time.monotonic() < deadline, "its workers never started"
            time.sleep(0.1)
        time.sleep(1.0)  # the workers are at work
        assert main.poll() is None
        main.send_signal(signal.SIGKILL)
        main.wait()
        time.sleep(GRACE_S)
        return process_group(main.pid)
    finally:
        for pid, _ in process_group(main.pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


@pytest.mark.slow
def test_a_killed_two_process_training_leaves_no_process(tmp_path, sets):
    cfg = tiny_config(tmp_path / "cfg", sets["waymo"], iterations=2000, workers=2, checkpoint_every=1000)
    # the resource tracker, two ranks and at least one data-loader worker of a rank
    left = _kill_when_workers_run(["train", str(cfg), "--out", str(tmp_path / "run"), "--device", "cpu",
                                   "--processes", "2"], 4, tmp_path)
    assert left == []


@pytest.mark.slow
def test_a_killed_test_leaves_no_data_loader_worker(tmp_path, sets):
    from cornerpoint3d.commands.main import main

    cfg = tiny_config(tmp_path / "cfg", sets["waymo"], iterations=1)
    run = tmp_path / "run"
    assert main(["train", str(cfg), "--out", str(run), "--device", "cpu", "--processes", "1"]) == 0
    ckpt = run / "checkpoints" / "iter_00000001.pt"
    target = tmp_path / "target"  # enough frames to be still at work when killed
    generate("kitti", target, frames=60, seed=5, val_fraction=1.0, workers=2, progress=False)
    left = _kill_when_workers_run(["test", "--ckpt", str(ckpt), "--data", str(target), "--out",
                                   str(tmp_path / "test"), "--device", "cpu", "--set", "eval.num_workers=2",
                                   "--set", "eval.batch_size=1"], 2, tmp_path)
    assert left == []
