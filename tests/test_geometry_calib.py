"""KITTI calib and the camera-box edge, on real KITTI frames."""

import numpy as np
import pytest

from cornerpoint3d.data.formats.kitti import read_kitti_file
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.boxes import points_in_boxes, wrap_angle
from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.geometry.frames import (
    camera_bev_corners, lidar_to_pseudo_camera, pseudo_camera_to_lidar, ry_to_yaw, yaw_to_ry,
)


@pytest.mark.parametrize("frame", ["000000", "000001", "000002"])
def test_label_round_trip_and_2d_boxes(kitti_real_dir, frame):
    calib = KittiCalib.from_file(kitti_real_dir / "calib" / f"{frame}.txt")
    objs = read_kitti_file(kitti_real_dir / "label_2" / f"{frame}.txt")
    keep = objs.name != "DontCare"
    cam = objs.camera_boxes()[keep]
    lidar = calib.camera_boxes_to_lidar(cam)
    back = calib.lidar_boxes_to_camera(lidar)
    np.testing.assert_allclose(back[:, :6], cam[:, :6], atol=1e-9)
    np.testing.assert_allclose(wrap_angle(back[:, 6] - cam[:, 6]), 0.0, atol=1e-9)
    # projecting the 3D box with P2 reproduces the annotated 2D box to a pixel or two
    # (vehicles); a pedestrian's annotated box is its silhouette, inside the projection.
    box2d, _ = calib.lidar_boxes_to_image_boxes(lidar)
    rigid = objs.name[keep] != "Pedestrian"
    np.testing.assert_allclose(box2d[rigid], objs.bbox[keep][rigid], atol=2.0)
    ann = objs.bbox[keep][~rigid]
    assert np.all(box2d[~rigid][:, :2] <= ann[:, :2] + 2) and np.all(box2d[~rigid][:, 2:] >= ann[:, 2:] - 2)


def test_real_points_fall_in_real_boxes(kitti_real_dir):
    # frame 000000: one pedestrian; the samples README counts 376 points inside
    calib = KittiCalib.from_file(kitti_real_dir / "calib" / "000000.txt")
    objs = read_kitti_file(kitti_real_dir / "label_2" / "000000.txt")
    pts = np.fromfile(kitti_real_dir / "velodyne" / "000000.bin", dtype=np.float32).reshape(-1, 4)
    lidar = calib.camera_boxes_to_lidar(objs.camera_boxes())
    n = points_in_boxes(pts, lidar).sum(0)
    assert 360 <= n[0] <= 390


def test_lidar_points_project_into_image(kitti_real_dir):
    calib = KittiCalib.from_file(kitti_real_dir / "calib" / "000000.txt")
    pts = np.array([[10.0, 0.0, -1.0], [20.0, 2.0, 0.0]])
    uv, depth = calib.lidar_to_image(pts)
    assert np.all(depth > 0)
    assert np.all((uv[:, 0] > 0) & (uv[:, 0] < 1242) & (uv[:, 1] > 0) & (uv[:, 1] < 375))
    np.testing.assert_allclose(calib.rect_to_lidar(calib.lidar_to_rect(pts)), pts, atol=1e-9)


def test_calib_text_round_trip(tmp_path, kitti_real_dir):
    calib = KittiCalib.from_file(kitti_real_dir / "calib" / "000001.txt")
    p = tmp_path / "c.txt"
    p.write_text(calib.to_text())
    again = KittiCalib.from_file(p)
    np.testing.assert_allclose(again.P2, calib.P2)
    np.testing.assert_allclose(again.Tr_velo_to_cam, calib.Tr_velo_to_cam)


def test_calib_errors_name_file_and_line(tmp_path):
    p = tmp_path / "bad.txt"
    p.write_text("P2: 1 2 3\nR0_rect: 1 0 0 0 1 0 0 0 1\n")
    with pytest.raises(InputError, match=r"bad.txt:1: 'P2' needs 12 numbers"):
        KittiCalib.from_file(p)
    p.write_text("P2: 1 2 x 4 5 6 7 8 9 10 11 12\n")
    with pytest.raises(InputError, match=r"bad.txt:1: non-numeric"):
        KittiCalib.from_file(p)
    with pytest.raises(InputError, match="calib file not found"):
        KittiCalib.from_file(tmp_path / "missing.txt")


def test_pseudo_camera_frame():
    lidar = np.array([[10.0, 2.0, -0.8, 4.0, 1.8, 1.6, 0.3], [-5.0, -7.0, 0.1, 4.5, 2.0, 1.7, -2.0]])
    cam = lidar_to_pseudo_camera(lidar)
    np.testing.assert_allclose(cam[0, :3], [-2.0, 0.8 + 0.8, 10.0])
    back = pseudo_camera_to_lidar(cam)
    np.testing.assert_allclose(back[:, :6], lidar[:, :6], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(back[:, 6] - lidar[:, 6]), 0, atol=1e-12)
    np.testing.assert_allclose(ry_to_yaw(yaw_to_ry(np.array([0.3]))), [0.3])
    # the camera BEV corners are the LiDAR BEV corners mapped by (x, y) -> (-y, x)
    from cornerpoint3d.geometry.boxes import corners_bev
    lc = corners_bev(lidar)
    cc = camera_bev_corners(cam[:, [0, 2, 3, 5, 6]])
    mapped = np.stack([-lc[..., 1], lc[..., 0]], -1)
    for k in range(2):
        d = np.linalg.norm(cc[k][:, None] - mapped[k][None], axis=-1)
        assert d.min(1).max() < 1e-9
