"""The BEV pictures of `viz` and `predict --png`: one drawing function, a score threshold, the
camera's field of view, a view fitted to what the model saw, labels inside the frame."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE, KittiCalib
from cornerpoint3d.viz import bev

ROOT = Path(__file__).resolve().parents[1]
KITTI = ROOT / "tests" / "data" / "real" / "kitti_object_vis" / "data" / "object" / "training"
CENTERPOINT = ROOT / "checkpoints" / "centerpoint_sim-waymo.pt"


@pytest.fixture()
def drawn(monkeypatch):
    """The arguments of every ``render_bev`` call (the picture is not written)."""
    calls = []
    monkeypatch.setattr(bev, "render_bev", lambda path, points, *a, **k: calls.append((points, a, k)))
    return calls


def test_the_camera_view_is_kittis_horizontal_field_of_view():
    calib = KittiCalib.from_file(KITTI / "calib" / "000001.txt")
    apex, left, right = bev.camera_fov_polygon(calib, 80.0)
    assert np.linalg.norm(apex) < 0.5  # the camera sits near the LiDAR
    angle = math.atan2(left[1] - apex[1], left[0] - apex[0]) - math.atan2(right[1] - apex[1], right[0] - apex[0])
    fx, cx = calib.P2[0, 0], calib.P2[0, 2]
    expected = math.atan2(cx, fx) + math.atan2(KITTI_IMAGE_SIZE[0] - cx, fx)
    assert angle == pytest.approx(expected, abs=0.01) and 1.3 < angle < 1.5
    inside = bev.inside_polygon(np.array([[30.0, 0.0], [-30.0, 0.0], [30.0, 60.0]]), bev.camera_fov_polygon(calib, 200))
    assert inside.tolist() == [True, False, False]


def test_a_360_degree_scan_is_drawn_around_the_cameras_view():
    calib = KittiCalib.from_file(KITTI / "calib" / "000001.txt")
    rng = np.random.default_rng(0)
    angle, dist = rng.uniform(-np.pi, np.pi, 20000), rng.uniform(2, 60, 20000)
    points = np.column_stack([dist * np.cos(angle), dist * np.sin(angle)])
    points = np.vstack([points, [[-79.0, 0.0], [0.0, 79.0]]])  # a few far returns
    full = bev.bev_view(points)
    fitted = bev.bev_view(points, fov=bev.camera_fov_polygon(calib, 200.0))
    assert full[0] < -55 and full[2] > 55
    assert fitted[0] > -4 and fitted[2] > 55 and 35 < fitted[3] < 45  # the front, as wide as the view (60 m x sin 41 deg)


def test_score_labels_stay_inside_the_picture():
    view = (0.0, 0.0, 50.0, 50.0)
    for x, y in [(49.9, 49.9), (0.1, 20.0), (50.5, -1.0)]:
        lx, ly, ha, va = bev._label_position(x, y, view)
        assert 0.0 < lx < 50.0 and 0.0 < ly < 50.0
    assert bev._label_position(49.9, 49.9, view)[2:] == ("right", "top")
    assert bev._label_position(10.0, 10.0, view) == (10.0, 10.0, "left", "bottom")


def test_viz_draws_only_the_predictions_above_its_threshold_and_the_camera_view(drawn, tmp_path):
    pred = tmp_path / "pred"
    pred.mkdir()
    row = "Car 0.00 0 0.00 0 0 50 50 1.5 1.6 3.9 {x} 1.7 {z} 0.0 {s}\n"
    (pred / "000001.txt").write_text(row.format(x=1.0, z=15.0, s=0.9) + row.format(x=-2.0, z=20.0, s=0.1))
    args = ["viz", "--data", str(KITTI.parent), "--frames", "000001", "--pred", str(pred), "--domain", "kitti",
            "--out", str(tmp_path / "pictures")]
    assert main(args) == 0
    (_, (gt, boxes, scores), kwargs), = drawn
    assert scores.tolist() == [0.9] and boxes.shape == (1, 7)
    assert kwargs["fov"] is not None and "score >= 0.3" in kwargs["title"]
    assert main(args + ["--score-threshold", "0"]) == 0
    assert sorted(drawn[1][1][2].tolist()) == [0.1, 0.9]
    assert main(["viz", "--data", str(KITTI.parent), "--frames", "000001", "--domain", "nuscenes",
                 "--out", str(tmp_path / "p2")]) == 0
    assert drawn[2][2]["fov"] is None  # no camera rule for that data


def test_predict_png_marks_the_camera_view_the_model_was_limited_to(drawn, tmp_path):
    frame = str(KITTI / "velodyne" / "000001.bin")
    png = str(tmp_path / "p.png")
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "kitti", "--calib",
                 str(KITTI / "calib" / "000001.txt"), "--png", png, frame]) == 0
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "kitti", "--png", png, frame]) == 0
    assert drawn[0][2]["fov"] is not None and drawn[1][2]["fov"] is None
