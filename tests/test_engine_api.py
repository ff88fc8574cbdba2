"""The library API resolves a request once: one read of the run folder, one load of a checkpoint."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List

import pytest
import torch

from cornerpoint3d.config_schema import to_dict
from cornerpoint3d.engine import api
from cornerpoint3d.engine import trainer
from cornerpoint3d.engine.api import TestRequest, TrainRequest
from cornerpoint3d.engine.checkpoint import CheckpointDirectory
from cornerpoint3d.engine.config import load_experiment
from cornerpoint3d.engine.trainer import CHECKPOINT_DIR, TrainResult

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "checkpoints" / "centerpoint_sim-waymo.pt"
CONFIG = ROOT / "configs" / "cpu" / "centerpoint_sim-waymo.yaml"


def _count_loads(monkeypatch) -> List[Path]:
    """Every ``torch.load`` from now on, by file."""
    loads: List[Path] = []
    real = torch.load

    def counting(f, *args, **kwargs):
        loads.append(Path(f))
        return real(f, *args, **kwargs)

    monkeypatch.setattr(torch, "load", counting)
    return loads


def _count_listings(monkeypatch) -> Dict[str, int]:
    """How often a run's ``checkpoints/`` folder is looked into (``CheckpointDirectory.latest``)."""
    calls = {"latest": 0}
    real = CheckpointDirectory.latest

    def counting(self):
        calls["latest"] += 1
        return real(self)

    monkeypatch.setattr(CheckpointDirectory, "latest", counting)
    return calls


@pytest.fixture(scope="module")
def sim_kitti(small_sim_set) -> Path:
    return small_sim_set("kitti", frames=2, seed=5)


def test_test_loads_its_checkpoint_once(sim_kitti, tmp_path, monkeypatch, capsys):
    loads = _count_loads(monkeypatch)
    out = tmp_path / "out"
    summary = api.test(TestRequest(str(CHECKPOINT), str(sim_kitti), str(out), split="val", device="cpu"))
    assert loads == [CHECKPOINT]
    assert summary["frames"] == 1 and summary["checkpoint"] == str(CHECKPOINT)
    written = json.loads((out / api.SUMMARY_FILE).read_text())
    assert written["training_data"]["domain"] == "waymo" and written["simulator_mismatch"] is None
    assert "test: 1 frames" in capsys.readouterr().out


def test_test_errors_name_the_file(sim_kitti, tmp_path):
    from cornerpoint3d.errors import InputError

    missing = tmp_path / "nope.pt"
    with pytest.raises(InputError, match="checkpoint not found") as e:
        api.test(TestRequest(str(missing), str(sim_kitti), str(tmp_path / "o"), device="cpu"))
    assert str(missing) in str(e.value) and "\n" not in str(e.value)
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "mine.txt").write_text("x")
    with pytest.raises(InputError, match="did not write"):
        api.test(TestRequest(str(CHECKPOINT), str(sim_kitti), str(tmp_path / "taken"), device="cpu"))


def _fake_training(calls: List[Path]):
    """``run_training`` that records its run folder and trains nothing."""

    def run_training(job, run_dir, ctx, resume=True):
        calls.append(Path(run_dir))
        return TrainResult(job.train.iterations, None, None)

    return run_training


def test_resumed_train_reads_the_run_folder_once(tmp_path, monkeypatch, capsys):
    """A resumed run: the parent looks into ``checkpoints/`` and loads its latest checkpoint once
    (training itself, here replaced, loads it again to resume)."""
    cfg = load_experiment(str(CONFIG))
    out = tmp_path / "run"
    CheckpointDirectory(out / CHECKPOINT_DIR).save(
        {"model": {}, "config": to_dict(cfg), "iteration": 1, "data_order": {"world_size": 1, "batch_size": 2}}, 1)
    trained: List[Path] = []
    monkeypatch.setattr(trainer, "run_training", _fake_training(trained))
    monkeypatch.setattr(api, "run_training", _fake_training(trained), raising=False)
    monkeypatch.setattr("cornerpoint3d.engine.data_setup.training_samples", lambda *a: [])
    monkeypatch.setattr(api, "training_samples", lambda *a: [], raising=False)
    loads, listings = _count_loads(monkeypatch), _count_listings(monkeypatch)
    assert api.train(TrainRequest(str(CONFIG), str(out), device="cpu", processes="auto")) == 0
    assert trained == [out]
    assert listings["latest"] == 1
    assert loads == [out / CHECKPOINT_DIR / "iter_00000001.pt"]
    assert not (out / "config.yaml").exists()  # a run with checkpoints keeps its own config.yaml
    assert "iterations done" in capsys.readouterr().out
