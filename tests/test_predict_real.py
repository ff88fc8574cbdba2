"""`cornerpoint3d predict` with the shipped checkpoints on real LiDAR frames (tests/data/real).

The shipped CenterPoint was trained on the simulated Waymo-like domain only; on the
real KITTI frame 000008 it must still find the two clearly visible cars (7.9 m and
14.4 m ahead) with a confident detection whose centre is within 1 m, written in the
camera frame through the real calib. The nuScenes sweep (N x 5, intensity 0-255)
must go through the same command.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.data.formats.kitti import read_kitti_file

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "tests" / "data" / "real" / "mmdetection3d"
CHECKPOINTS = ROOT / "checkpoints"


@pytest.mark.parametrize("model", ["centerpoint", "cornerpoint3d"])
def test_predict_on_real_kitti_frame(tmp_path, model, capsys):
    out = tmp_path / "000008.txt"
    png = tmp_path / "000008.png"
    rc = main(["predict", "--ckpt", str(CHECKPOINTS / f"{model}_sim-waymo.pt"), "--domain", "kitti",
               "--calib", str(REAL / "derived/kitti/training/calib/000008.txt"), "--kitti-out", str(out),
               "--png", str(png), str(REAL / "demo/data/kitti/000008.bin")])
    assert rc == 0, capsys.readouterr().err
    dets = read_kitti_file(out, require_score=True)  # 16 columns, parseable
    assert len(dets) > 0 and png.stat().st_size > 10_000
    assert np.all((dets.score > 0) & (dets.score <= 1))
    if model == "centerpoint":
        gt = read_kitti_file(REAL / "derived/kitti/training/label_2/000008.txt")
        cam_d, cam_g = dets.camera_boxes(), gt.camera_boxes()
        for depth in (7.86, 14.44):  # the two unoccluded, untruncated cars of this frame
            j = int(np.argmin(np.abs(cam_g[:, 2] - depth)))
            dist = np.hypot(cam_d[:, 0] - cam_g[j, 0], cam_d[:, 2] - cam_g[j, 2])
            assert np.any((dist < 1.0) & (dets.score > 0.5)), f"car at {depth} m not found"


def test_predict_on_real_nuscenes_sweep(tmp_path, capsys):
    sweep = next((REAL / "demo/data/nuscenes").glob("*.pcd.bin"))
    png = tmp_path / "sweep.png"
    rc = main(["predict", "--ckpt", str(CHECKPOINTS / "centerpoint_sim-waymo.pt"), "--domain", "nuscenes",
               "--features", "5", "--intensity-scale", "255", "--png", str(png), str(sweep)])
    assert rc == 0, capsys.readouterr().err
    assert "detections in" in capsys.readouterr().out
    assert png.stat().st_size > 10_000


def test_predict_reads_the_nuscenes_sweep_as_n_x_5_by_default(capsys):
    sweep = next((REAL / "demo/data/nuscenes").glob("*.pcd.bin"))
    base = ["predict", "--ckpt", str(CHECKPOINTS / "centerpoint_sim-waymo.pt"), "--domain", "nuscenes",
            "--intensity-scale", "255", "--device", "cpu"]
    assert main(base + [str(sweep)]) == 0
    default = capsys.readouterr()
    assert main(base + ["--features", "5", str(sweep)]) == 0
    assert capsys.readouterr().out == default.out and "warning" not in default.err
    assert main(base + ["--features", "4", str(sweep)]) == 0  # the user's word wins, with a warning
    err = capsys.readouterr().err
    assert f"{sweep}: implausible points" in err and "looks like N x 5 read as N x 4" in err


def test_predict_warns_when_a_kitti_file_is_read_as_n_x_5(capsys):
    points = REAL / "tests/data/kitti/training/velodyne/000000.bin"  # 800 x 4 floats: also 640 x 5
    assert main(["predict", "--ckpt", str(CHECKPOINTS / "centerpoint_sim-waymo.pt"), "--domain", "kitti",
                 "--features", "5", "--device", "cpu", str(points)]) == 0
    assert "looks like N x 4 read as N x 5" in capsys.readouterr().err
