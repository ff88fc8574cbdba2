"""benchmarks/report_speed.py reads paths as `study report` does: from the current directory."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from test_study import ROOT, tiny_config  # noqa: F401  (fixture)
from test_study_seeds import _hand_written_study


def test_it_times_a_study_folder_of_another_directory(tmp_path, tiny_config):
    spec, out, _, _ = _hand_written_study(tmp_path, tiny_config)
    elsewhere = tmp_path / "checkout"
    elsewhere.mkdir()
    (elsewhere / "runs").mkdir()
    out.rename(elsewhere / "runs" / "study")
    (elsewhere / "spec.yaml").write_text(Path(spec.path).read_text())
    command = [sys.executable, str(ROOT / "benchmarks" / "report_speed.py"), "runs/study", "--spec", "spec.yaml",
               "--figures", "--jobs", "2"]
    done = subprocess.run(command, cwd=elsewhere, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          env=dict(os.environ, PYTHONPATH=str(ROOT / "src")))
    assert done.returncode == 0, done.stderr[-2000:]
    assert "report of 1 tables of spec.yaml: e" in done.stdout
    assert "this checkout:" in done.stdout and "claims {" in done.stdout
