"""Stage-two training from the command line: --init, the first-stage check, freezing, resume, test/predict."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from cornerpoint3d.commands.main import main

from test_engine_cli import _tiny_config, sim_data  # noqa: F401  (a fixture)

ROI_HEAD = """
  roi_head: {type: edgehead, grid_size: 3, pool_channels: 4, fc_channels: 8, rois_per_frame: 16,
             proposals: {pre_max: 100, post_max: 20, iou_threshold: 0.7,
                         train: {pre_max: 200, post_max: 32, iou_threshold: 0.8}}}
"""


def _stage_two_config(tmp_path: Path, first: Path, name: str = "edge.yaml", **model_diff) -> Path:
    text = first.read_text().replace("  name: cornerpoint3d\n", "  name: cornerpoint3d-edge\n" + ROI_HEAD)
    for old, new in model_diff.items():
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.slow
def test_stage_two_trains_on_a_frozen_first_stage_and_tests_alone(sim_data, tmp_path, capsys):  # noqa: F811
    first_cfg = _tiny_config(tmp_path, sim_data["waymo"])
    first_run = tmp_path / "first"
    assert main(["train", str(first_cfg), "--out", str(first_run), "--device", "cpu", "--threads", "1"]) == 0
    first_ckpt = first_run / "checkpoints" / "iter_00000002.pt"
    edge_cfg = _stage_two_config(tmp_path, first_cfg)
    run = tmp_path / "edge"
    capsys.readouterr()

    # without a first stage, or with one whose config differs, nothing starts (one line, no folder)
    assert main(["train", str(edge_cfg), "--out", str(run), "--device", "cpu"]) == 1
    assert "--init" in capsys.readouterr().err and not run.exists()
    other = _stage_two_config(tmp_path, first_cfg, "other.yaml", **{"channels: [4, 8, 8, 8]": "channels: [4, 8, 8, 16]"})
    assert main(["train", str(other), "--out", str(run), "--device", "cpu", "--init", str(first_ckpt)]) == 1
    err = capsys.readouterr().err
    assert "differs from the declared first stage at 'model.backbone_3d.channels" in err
    assert str(first_ckpt) in err and not run.exists()

    assert main(["train", str(edge_cfg), "--out", str(run), "--device", "cpu", "--threads", "1",
                 "--init", str(first_ckpt)]) == 0
    assert "initial weights" not in capsys.readouterr().err  # the first stage's own training data
    ckpt = run / "checkpoints" / "iter_00000002.pt"
    state = torch.load(ckpt, weights_only=True)["model"]
    first_state = torch.load(first_ckpt, weights_only=True)["model"]
    # the first stage inside is bit-identical to the checkpoint it started from (BatchNorm statistics too)
    assert all(torch.equal(state[f"first_stage.{k}"], v) for k, v in first_state.items())
    assert any(k.startswith("roi_head.") for k in state)
    assert set(json.loads(json.dumps(torch.load(ckpt, weights_only=True)["config"]["model"]["roi_head"]))) >= {
        "type", "target"}

    # resumed after iteration 1: the same weights as the straight run
    straight = {k: v.clone() for k, v in state.items()}
    ckpt.unlink()
    (run / "checkpoints" / "latest").write_text("iter_00000001.pt\n")
    assert main(["train", str(edge_cfg), "--out", str(run), "--device", "cpu", "--threads", "1",
                 "--init", str(first_ckpt)]) == 0
    resumed = torch.load(ckpt, weights_only=True)["model"]
    assert all(torch.equal(straight[k], resumed[k]) for k in straight)

    # a RoI head trained on another domain than its first stage: one warning line, and it trains
    elsewhere = tmp_path / "edge_elsewhere"
    assert main(["train", str(edge_cfg), "--out", str(elsewhere), "--device", "cpu", "--threads", "1",
                 "--init", str(first_ckpt), "--data", str(sim_data["kitti"])]) == 0
    warned = [line for line in capsys.readouterr().err.splitlines() if "initial weights" in line]
    assert len(warned) == 1 and "domain 'waymo' against 'kitti'" in warned[0]

    # a two-stage checkpoint is not a first stage
    again = tmp_path / "again"
    assert main(["train", str(edge_cfg), "--out", str(again), "--device", "cpu", "--init", str(ckpt)]) == 1
    assert "one-stage checkpoint" in capsys.readouterr().err

    # test and predict take the stage-two checkpoint alone
    out = tmp_path / "test"
    assert main(["test", "--ckpt", str(ckpt), "--data", str(sim_data["kitti"]), "--split", "val",
                 "--out", str(out), "--device", "cpu"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["results"]["Car"]) >= {"bev", "3d", "cs_bev", "cs_abs"}
    points = sim_data["waymo"] / "training" / "velodyne" / "000000.bin"
    assert main(["predict", "--ckpt", str(ckpt), "--domain", "waymo", "--device", "cpu", "--score-threshold", "0",
                 "--kitti-out", str(tmp_path / "p.txt"), str(points)]) == 0
    assert main(["test", "--ckpt", str(ckpt), "--data", str(sim_data["kitti"]), "--split", "val",
                 "--out", str(tmp_path / "t2"), "--device", "cpu", "--set", "model.roi_head.postprocess.score_threshold=0.5"]) == 0
    assert main(["test", "--ckpt", str(ckpt), "--data", str(sim_data["kitti"]), "--split", "val",
                 "--out", str(tmp_path / "t3"), "--device", "cpu", "--set", "model.roi_head.fc_channels=4"]) == 1
