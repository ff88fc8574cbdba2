"""`test` evaluates the ground truth inside the model's BEV range unless told otherwise."""

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.engine.target_eval import labels_in_range
from cornerpoint3d.geometry.calib import KittiCalib


def _labels(calib: KittiCalib, lidar_boxes: np.ndarray, names) -> KittiObjects:
    cam = calib.lidar_boxes_to_camera(lidar_boxes)
    n = len(names)
    return KittiObjects(name=np.array(names, dtype=object), truncated=np.zeros(n), occluded=np.zeros(n, dtype=np.int64),
                        alpha=np.zeros(n), bbox=np.tile([0, 0, 50, 50.0], (n, 1)),
                        dimensions=cam[:, [4, 5, 3]], location=cam[:, :3], rotation_y=cam[:, 6])


def test_labels_outside_the_bev_range_are_dropped_dontcare_kept(kitti_real_dir):
    calib = KittiCalib.from_file(kitti_real_dir / "calib" / "000001.txt")
    boxes = np.array([[10.0, 2.0, -0.9, 4.0, 1.7, 1.5, 0.0],     # inside
                      [50.0, 0.0, -0.9, 4.0, 1.7, 1.5, 0.0],     # beyond x max
                      [20.0, -39.0, -0.9, 4.0, 1.7, 1.5, 0.0],   # beyond y min
                      [5.0, 0.0, -0.9, 4.0, 1.7, 1.5, 0.0]])     # inside (DontCare below)
    labels = _labels(calib, boxes, ["Car", "Car", "Van", "DontCare"])
    kept = labels_in_range(labels, calib, (-38.4, -38.4, -2.0, 38.4, 38.4, 4.0))
    assert list(kept.name) == ["Car", "DontCare"]
    np.testing.assert_allclose(kept.location[0], labels.location[0])
    # a range that covers everything keeps everything; no calib -> unchanged
    assert len(labels_in_range(labels, calib, (-75.2, -75.2, -2, 75.2, 75.2, 4))) == 4
    assert len(labels_in_range(labels, None, (-1, -1, -1, 1, 1, 1))) == 4
