"""The voxel grid's size, written once (``geometry.grid``), and its bound on the dense size."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cornerpoint3d.config_compose import parse_set
from cornerpoint3d.data import voxelize
from cornerpoint3d.engine.config import load_experiment
from cornerpoint3d.errors import ConfigError
from cornerpoint3d.geometry.grid import MAX_DENSE_VOXELS, grid_size
from cornerpoint3d.models.config import GridConfig

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "cpu" / "second_sim-waymo.yaml"


def test_one_formula_for_the_config_and_the_voxelizer():
    pr, vs = (-75.2, -75.2, -2.0, 75.2, 75.2, 4.0), (0.1, 0.1, 0.15)
    assert grid_size(pr, vs) == (1504, 1504, 40) == GridConfig(pr, vs).grid_size
    assert voxelize.grid_size is grid_size and voxelize.spatial_shape(pr, vs) == (40, 1504, 1504)
    assert grid_size((0, -40, -3, 70.4, 40, 1), (0.05, 0.05, 0.1)) == (1408, 1600, 40)
    assert grid_size((0, 0, 0, 2.5, 3.5, 1), (1, 1, 1)) == (2, 4, 1)  # round half to even, as np.round


def test_a_grid_at_the_bound_is_taken_and_one_voxel_layer_more_is_refused():
    assert grid_size((0, 0, 0, 1024, 1024, 1024), (1, 1, 1)) == (1024, 1024, 1024)  # 2**30
    assert MAX_DENSE_VOXELS == 1024 ** 3
    with pytest.raises(ValueError, match=r"^voxel_size \[1\.0, 1\.0, 1\.0\] cuts point_range .* into "
                                         r"1024 x 1024 x 1025 = 1\.07e\+09 voxels, more than the 1\.07e\+09"):
        grid_size((0, 0, 0, 1024, 1024, 1025), (1, 1, 1))
    with pytest.raises(ValueError, match="voxel_size must be > 0"):
        grid_size((0, 0, 0, 1, 1, 1), (1, 0, 1))
    with pytest.raises(ValueError, match="point_range max must exceed min on axis y"):
        grid_size((0, 1, 0, 1, 1, 1), (1, 1, 1))


def test_a_micrometre_voxel_is_refused_at_config_time_naming_the_key():
    with pytest.raises(ValueError, match="voxel_size"):
        GridConfig(voxel_size=(1e-6, 1e-6, 1e-6))
    with pytest.raises(ConfigError, match=r"second_sim-waymo\.yaml: 'grid': voxel_size \[1e-06, 1e-06, 1e-06\] "
                                          r"cuts point_range .* = 3\.54e\+22 voxels, more than the 1\.07e\+09"):
        load_experiment(CONFIG, [parse_set("grid.voxel_size=[0.000001, 0.000001, 0.000001]")])


def test_the_command_line_prints_the_refusal_on_one_line(tmp_path):
    run = subprocess.run([sys.executable, "-m", "cornerpoint3d", "train", str(CONFIG), "--out", str(tmp_path / "run"),
                          "--set", "grid.voxel_size=[0.000001, 0.000001, 0.000001]"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 1 and run.stdout == ""
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "'grid': voxel_size" in lines[0] and "Traceback" not in run.stderr
    assert not (tmp_path / "run").exists()
