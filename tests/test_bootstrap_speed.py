"""benchmarks/bootstrap_speed.py: it times the two intervals of two test outputs, and refuses other folders."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
EXAMPLE = ROOT / "src" / "cornerpoint3d" / "examples" / "kitti_small"


def _test_output(folder: Path, predictions: str) -> Path:
    shutil.copytree(EXAMPLE / "label_2", folder / "ground_truth")
    shutil.copytree(EXAMPLE / predictions, folder / "predictions")
    (folder / "summary.json").write_text(json.dumps({"protocol": "kitti"}))
    return folder


def test_the_benchmark_times_both_intervals(tmp_path, capsys):
    import bootstrap_speed

    a, b = _test_output(tmp_path / "a", "pred_a"), _test_output(tmp_path / "b", "pred_b")
    assert bootstrap_speed.main([str(a), str(b), "--replicates", "20", "--rounds", "2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "30 frames, 20 replicates, median of 2"
    assert "bootstrap_ap" in out[1] and "bootstrap_difference" in out[1]
    with pytest.raises(SystemExit, match="not a test output"):
        bootstrap_speed.main([str(tmp_path), str(b)])
