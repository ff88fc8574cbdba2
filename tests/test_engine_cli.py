"""train / test / predict / viz commands: an oracle end to end, errors exit 1 with a message."""

from __future__ import annotations

import json
from pathlib import Path
from typing import List

import numpy as np
import pytest
import torch

from cornerpoint3d.sim.generate import SIMULATOR_VERSION
from torch import nn

from cornerpoint3d.commands.main import main
from cornerpoint3d.data.formats.kitti import read_kitti_file
from cornerpoint3d.engine.config import experiment_from_dict
from cornerpoint3d.engine.target_eval import PREDICTIONS_DIR, TargetRun, evaluate_on_target
from cornerpoint3d.models.batch import Detections, VoxelBatch

CPU = torch.device("cpu")


@pytest.fixture(scope="module")
def sim_data(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("sim")
    out = {}
    # enough frames for >= 40 ground-truth cars: the KITTI AP samples 41 score thresholds
    # along the recall, so with fewer cars even a perfect detector scores below 100
    for domain, seed, frames in (("kitti", 3, 24), ("waymo", 4, 6)):
        path = root / f"sim-{domain}"
        assert main(["sim", "generate", "--domain", domain, "--frames", str(frames), "--seed", str(seed),
                     "--out", str(path), "--no-progress", "--val-fraction", "0.5"]) == 0
        out[domain] = path
    return out


class OracleDetector(nn.Module):
    """Returns the (integrated, shifted) ground truth of the batch as its detections."""

    def predict(self, batch: VoxelBatch) -> List[Detections]:
        return [Detections(boxes=b.clone(), scores=torch.linspace(0.9, 0.2, len(b)), labels=l.clone())
                for b, l in zip(batch.gt_boxes, batch.gt_labels)]


def _paper_grid_config():
    return experiment_from_dict({
        "data": {"root": "unused", "class_names": ["Car"], "point_features": 3},
        "grid": {"point_range": [-75.2, -75.2, -2, 75.2, 75.2, 4], "voxel_size": [0.1, 0.1, 0.15]},
        "model": {"vfe": {"num_point_features": 3}, "head": {"type": "centre_heatmap"}},
    })


@pytest.mark.parametrize("domain, protocol, level", [("kitti", "kitti", "hard"), ("waymo", "overall", "overall")])
def test_oracle_predictions_round_trip_through_the_target_frame(sim_data, tmp_path, domain, protocol, level):
    """Ground truth fed through shift -> un-shift -> calib -> KITTI files scores AP 100."""
    cfg = _paper_grid_config()
    summary = evaluate_on_target(OracleDetector(), cfg, TargetRun(str(sim_data[domain]), None), tmp_path, CPU)
    assert summary["protocol"] == protocol and summary["detections"] > 0
    assert summary["z_shift"] == (1.6 if domain == "kitti" else 0.0)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["protocol"] == protocol and metrics["cs_definition"] == "paper"
    assert metrics["num_gt"]["Car"][level] >= 40
    for metric in ("bev", "3d", "cs_bev", "cs_abs"):
        assert metrics["results"]["Car"][metric]["R40"][level] == pytest.approx(100.0, abs=0.01), metric
    # the written boxes are the labels' boxes (camera frame), to file precision
    for pred_file in sorted((tmp_path / PREDICTIONS_DIR).glob("*.txt")):
        pred = read_kitti_file(pred_file, require_score=True)
        label = read_kitti_file(sim_data[domain] / "training" / "label_2" / pred_file.name)
        for loc, ry in zip(pred.location, pred.rotation_y):
            d = np.abs(label.location - loc).sum(axis=1)
            assert d.min() < 2e-3
            assert abs(np.cos(label.rotation_y[d.argmin()] - ry) - 1) < 1e-5


def _tiny_config(tmp_path: Path, data_root: Path) -> Path:
    text = f"""
data:
  root: {data_root}
  class_names: [Car]
  point_features: 3
  max_voxels_train: 8000
  max_voxels_test: 8000
grid: {{point_range: [-25.6, -25.6, -2.0, 25.6, 25.6, 4.0], voxel_size: [0.4, 0.4, 0.3]}}
model:
  name: cornerpoint3d
  vfe: {{num_point_features: 3}}
  backbone_3d: {{channels: [4, 8, 8, 8], blocks_per_stage: [0, 0, 0, 0], out_channels: 8, stage4_padding_z: 1}}
  bev_backbone: {{layer_nums: [0], layer_strides: [1], num_filters: [8], upsample_strides: [2],
                  num_upsample_filters: [8]}}
  head: {{type: corner_heatmap, head_channels: 8, num_conv: 1, postprocess: {{score_threshold: 0.0}}, top_k: 20}}
train: {{iterations: 2, batch_size_per_gpu: 2, checkpoint_every: 1, log_every: 1, num_workers: 0,
         tensorboard: true}}
eval: {{num_workers: 0, batch_size: 2}}
"""
    path = tmp_path / "tiny.yaml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_train_test_predict_viz_commands(sim_data, tmp_path, capsys):
    cfg = _tiny_config(tmp_path, sim_data["waymo"])
    run = tmp_path / "run"
    assert main(["train", str(cfg), "--out", str(run), "--device", "cpu", "--threads", "1"]) == 0
    ckpt = run / "checkpoints" / "iter_00000002.pt"
    assert ckpt.is_file() and (run / "config.yaml").is_file() and (run / "train_log.csv").is_file()
    trained_on = torch.load(ckpt, weights_only=True)["training_data"]
    assert trained_on["domain"] == "waymo" and trained_on["simulator_version"] == SIMULATOR_VERSION
    assert any((run / "tensorboard").iterdir())
    # a run stopped after iteration 1 and started again ends with the same weights (real detector, spconv)
    straight = {k: v.clone() for k, v in torch.load(ckpt, weights_only=True)["model"].items()}
    ckpt.unlink()
    (run / "checkpoints" / "latest").write_text("iter_00000001.pt\n")
    assert main(["train", str(cfg), "--out", str(run), "--device", "cpu", "--threads", "1"]) == 0
    resumed = torch.load(ckpt, weights_only=True)["model"]
    assert all(torch.equal(straight[k], resumed[k]) for k in straight)
    # the same command again: nothing left to do, the checkpoint is untouched
    mtime = ckpt.stat().st_mtime_ns
    assert main(["train", str(cfg), "--out", str(run), "--device", "cpu"]) == 0
    assert ckpt.stat().st_mtime_ns == mtime
    assert main(["train", str(cfg), "--out", str(run), "--resume", "never"]) == 1
    assert "already holds checkpoints" in capsys.readouterr().err

    out = tmp_path / "test"
    assert main(["test", "--ckpt", str(ckpt), "--data", str(sim_data["kitti"]), "--split", "val",
                 "--out", str(out), "--device", "cpu", "--bootstrap", "20"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    # the labels as evaluated are written: `eval` on them and the predictions gives the same metrics
    again = tmp_path / "again.json"
    assert main(["eval", "--gt", str(out / "ground_truth"), "--pred", str(out / PREDICTIONS_DIR), "--classes", "Car",
                 "--json", str(again)]) == 0
    assert json.loads(again.read_text())["results"] == metrics["results"]
    interval = metrics["bootstrap"]["intervals"]["Car"]["bev"]["R40"]["moderate"]
    assert interval["low"] <= metrics["results"]["Car"]["bev"]["R40"]["moderate"] <= interval["high"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["training_data"] == trained_on and summary["simulator_mismatch"] is None
    assert metrics["protocol"] == "kitti" and set(metrics["results"]["Car"]) >= {"bev", "3d", "cs_bev", "cs_abs"}
    val_ids = (sim_data["kitti"] / "ImageSets" / "val.txt").read_text().split()
    assert sorted(p.stem for p in (out / PREDICTIONS_DIR).glob("*.txt")) == sorted(val_ids)

    points = sim_data["waymo"] / "training" / "velodyne" / "000000.bin"
    kitti_out, png = tmp_path / "pred.txt", tmp_path / "pred.png"
    assert main(["predict", "--ckpt", str(ckpt), "--domain", "waymo", "--device", "cpu",
                 "--kitti-out", str(kitti_out), "--png", str(png), str(points)]) == 0
    assert "detections in" in capsys.readouterr().out
    read_kitti_file(kitti_out, require_score=True)  # well-formed 16-column lines (maybe none)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    viz = tmp_path / "viz"
    assert main(["viz", "--data", str(sim_data["kitti"]), "--frames", ",".join(val_ids), "--pred",
                 str(out / PREDICTIONS_DIR), "--ckpt", str(ckpt), "--heatmap", "--out", str(viz)]) == 0
    assert sorted(p.stem for p in viz.glob("*.png")) == sorted(val_ids)


def test_command_errors_exit_1_with_a_message(sim_data, tmp_path, capsys):
    missing = tmp_path / "nope.pt"
    assert main(["test", "--ckpt", str(missing), "--data", str(sim_data["kitti"]), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "checkpoint not found" in err and str(missing) in err and "Traceback" not in err

    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00" * 64)
    assert main(["predict", "--ckpt", str(junk), "--domain", "kitti", str(junk)]) == 1
    assert "unknown point file type" in capsys.readouterr().err  # the points are checked first

    points = tmp_path / "points.npy"
    np.save(points, np.zeros((10, 4), dtype=np.float32))
    assert main(["predict", "--ckpt", str(junk), str(points)]) == 1
    assert "--z-shift" in capsys.readouterr().err
    assert main(["predict", "--ckpt", str(junk), "--z-shift", "1.7", str(points)]) == 1
    assert "not a checkpoint" in capsys.readouterr().err
    np.save(points, np.zeros((10, 2), dtype=np.float32))
    assert main(["predict", "--ckpt", str(junk), "--z-shift", "1.7", str(points)]) == 1
    assert "(N, F>=3)" in capsys.readouterr().err

    assert main(["viz", "--data", str(sim_data["kitti"]), "--frames", "000000", "--heatmap",
                 "--out", str(tmp_path / "v")]) == 1
    assert "--heatmap needs --ckpt" in capsys.readouterr().err
    assert main(["viz", "--data", str(sim_data["kitti"]), "--frames", "../x", "--out", str(tmp_path / "v")]) == 1
    assert "not a valid frame id" in capsys.readouterr().err
