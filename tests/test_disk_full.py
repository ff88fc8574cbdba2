"""A full disk (ENOSPC) in train, test and sim generate: one line naming the file, the earlier
output kept, and sim_generate.json claiming only the frames on disk."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.sim.generate import RECORD_NAME

from run_fixtures import tiny_config, tiny_sets


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    return tiny_sets(tmp_path_factory.mktemp("data"))


def _disk_full_when_writing(monkeypatch, fragment: str) -> None:
    """Make every atomic write whose temporary's path holds ``fragment`` fail with ENOSPC."""
    import cornerpoint3d.io_utils as io_utils

    real_fsync = os.fsync

    def fsync(fd: int) -> None:
        if fragment in os.readlink(f"/proc/self/fd/{fd}"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(io_utils.os, "fsync", fsync)


def _one_error_line(capsys) -> str:
    lines = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(lines) == 1, lines
    return lines[0]


def test_sim_generate_on_a_full_disk_keeps_its_frames_and_a_true_record(tmp_path, monkeypatch, capsys):
    out = tmp_path / "sim"
    _disk_full_when_writing(monkeypatch, "000003.bin")
    assert main(["sim", "generate", "--domain", "kitti", "--frames", "12", "--seed", "1", "--out", str(out),
                 "--no-progress"]) == 1
    line = _one_error_line(capsys)
    assert "no space left on device" in line and str(out / "training" / "velodyne" / "000003.bin") in line
    record = json.loads((out / RECORD_NAME).read_text())
    labels = sorted(p.name for p in (out / "training" / "label_2").glob("*.txt"))
    assert labels == ["000000.txt", "000001.txt", "000002.txt"]
    assert record["frames"] == 3 and record["frames_requested"] == 12  # never more than are there
    assert not (out / "domain.json").exists()
    monkeypatch.undo()  # space again: the same command completes the set
    assert main(["sim", "generate", "--domain", "kitti", "--frames", "12", "--seed", "1", "--out", str(out),
                 "--no-progress"]) == 0
    record = json.loads((out / RECORD_NAME).read_text())
    assert record["frames"] == 12 and "frames_requested" not in record
    assert len(list((out / "training" / "label_2").glob("*.txt"))) == 12


def test_train_on_a_full_disk_says_so_and_keeps_the_last_checkpoint(tmp_path, sets, monkeypatch, capsys):
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory, load_checkpoint

    cfg = tiny_config(tmp_path / "cfg", sets["waymo"], iterations=2)
    out = tmp_path / "run"
    _disk_full_when_writing(monkeypatch, ".iter_00000002.pt.")
    assert main(["train", str(cfg), "--out", str(out), "--device", "cpu", "--processes", "1"]) == 1
    line = _one_error_line(capsys)
    assert "no space left on device" in line and str(out / "checkpoints" / "iter_00000002.pt") in line
    latest = CheckpointDirectory(out / "checkpoints").latest()
    assert latest.name == "iter_00000001.pt" and load_checkpoint(latest)["iteration"] == 1
    assert not list((out / "checkpoints").glob(".*.tmp"))


def test_test_on_a_full_disk_keeps_the_earlier_output(tmp_path, sets, monkeypatch, capsys):
    cfg = tiny_config(tmp_path / "cfg", sets["waymo"], iterations=1)
    run = tmp_path / "run"
    assert main(["train", str(cfg), "--out", str(run), "--device", "cpu", "--processes", "1"]) == 0
    out = tmp_path / "test"
    args = ["test", "--ckpt", str(run / "checkpoints" / "iter_00000001.pt"), "--data", str(sets["kitti"]),
            "--out", str(out), "--device", "cpu"]
    assert main(args) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    _disk_full_when_writing(monkeypatch, "metrics.json")
    assert main(args) == 1
    line = _one_error_line(capsys)
    assert "no space left on device" in line and f"{out / 'metrics.json'}:" in line
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".test.") and p.name.endswith(".tmp")]
