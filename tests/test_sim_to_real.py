"""benchmarks/sim_to_real.py runs a shipped checkpoint over real KITTI frames and writes its figures.

Two frames of tests/data/real/kitti_tiny_3d (000006, 000007) with the small sim-KITTI SECOND:
three labelled cars lie inside its +-38.4 m range there (23.6 and 32.1 m in 000006, 25.3 m in
000007; tests/data/real/README.md).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from sim_to_real import main, real_frames  # noqa: E402

CKPT = ROOT / "checkpoints" / "second_k.pt"


def test_every_labelled_real_kitti_frame_is_found():
    frames = real_frames()
    assert [f.frame_id for f in frames["kitti_tiny_3d"]] == \
        (ROOT / "tests/data/real/kitti_tiny_3d/ImageSets/val.txt").read_text().split()
    assert [f.frame_id for f in frames["kitti_object_vis"]] == ["000000", "000001", "000002"]
    assert all(p.is_file() for fs in frames.values() for f in fs for p in (f.velodyne, f.label, f.calib))


def test_the_benchmark_runs_and_writes_its_json(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["--ckpt", str(CKPT), "--source", "kitti_tiny_3d", "--limit", "2", "--bootstrap", "20",
            "--device", "cpu", "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| second_k |" in printed and "AP_CS-ABS" in printed and "FP/frame 40+" in printed
    result = json.loads((out / "sim_to_real.json").read_text())
    assert result["frame_ids"] == ["000006", "000007"] and result["settings"]["bootstrap"] == 20
    (model,) = result["models"]
    assert model["model"] == "second_k" and model["frames"] == 2
    for ap in model["ap_car_moderate_r40"].values():
        assert 0.0 <= ap["low"] <= ap["value"] <= ap["high"] <= 100.0
    recall = model["recall"]["0.5"]
    assert [b["band"] for b in recall["bands"]] == ["0-20", "20-30", "30-40", "40+"]
    assert [b["total"] for b in recall["bands"]] == [0, 2, 1, 0] and recall["all"]["total"] == 3
    assert model["recall"]["0.7"]["all"]["count"] <= recall["all"]["count"] <= 3
    fp = model["false_positives_per_frame"]
    assert all(b["total"] == 2 for b in fp["bands"]) and fp["all"]["ratio"] == fp["all"]["count"] / 2
    assert sum(b["count"] for b in fp["bands"]) == fp["all"]["count"]
    assert [Path(p).name for p in model["pictures"]] == ["000006.png", "000007.png"]
    assert all(Path(p).stat().st_size > 10_000 for p in model["pictures"])
    assert json.loads((out / "runs/second_k/metrics.json").read_text())["num_frames"] == 2
    assert main(argv) == 0  # a rerun into the same folder replaces its outputs
    assert json.loads((out / "sim_to_real.json").read_text())["models"][0]["recall"] == model["recall"]


def test_a_missing_checkpoint_is_one_line(tmp_path, capsys):
    assert main(["--ckpt", str(tmp_path / "none.pt"), "--limit", "1", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("sim_to_real: error:") and "none.pt" in err and "\n" not in err
