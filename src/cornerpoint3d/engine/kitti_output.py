"""Detections in the points frame -> KITTI result objects (16 columns) through a frame's calib.

The camera box comes from ``KittiCalib.lidar_boxes_to_camera`` (bottom centre in the
rectified camera frame, ``h, w, l``, ``ry``); the 2D box from projecting the 3D
corners with P2 and clipping to the image (``lidar_boxes_to_image_boxes``);
``alpha = ry - atan2(x_cam, z_cam)`` wrapped to [-pi, pi) (the observation angle).
For pseudo-camera targets (nuScenes/Waymo-like; R0 = I and the axis-swap
Tr_velo_to_cam the simulator writes, ``sim/calib.py``) the same code gives the pseudo-camera boxes
of ``geometry.frames``. Without any calib (a user's own sensor) the pseudo-camera
frame is used and the 2D boxes are zero (the overall protocol ignores them).
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.data.transforms import in_image_mask
from cornerpoint3d.geometry.boxes import as_boxes, wrap_angle
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE, KittiCalib
from cornerpoint3d.geometry.frames import lidar_to_pseudo_camera

#: Tr_velo_to_cam of a pseudo camera (x_cam = -y, y_cam = -z, z_cam = x), as ``sim/calib.py`` writes it.
PSEUDO_CAMERA_TR = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0]])


def boxes_in_image(calib: KittiCalib, boxes: np.ndarray,
                   image_size: Tuple[int, int] = KITTI_IMAGE_SIZE) -> np.ndarray:
    """``(K,)`` bool: the box centre projects into image_2 in front of the camera (KITTI FOV rule)."""
    b = as_boxes(boxes)
    if len(b) == 0:
        return np.zeros(0, dtype=bool)
    return in_image_mask(calib, b[:, :3], image_size)


def to_kitti_objects(boxes: np.ndarray, scores: np.ndarray, names: Sequence[str],
                     calib: Optional[KittiCalib],
                     image_size: Tuple[int, int] = KITTI_IMAGE_SIZE) -> KittiObjects:
    """KITTI result objects of ``boxes`` ``(K, 7)`` (points frame), ``scores`` ``(K,)``, ``names`` ``(K,)``."""
    b = as_boxes(boxes)
    if calib is not None:
        cam = calib.lidar_boxes_to_camera(b)
        bbox, _ = calib.lidar_boxes_to_image_boxes(b, image_size)
    else:
        cam = lidar_to_pseudo_camera(b)
        bbox = np.zeros((len(b), 4))
    x, z, ry = cam[:, 0], cam[:, 2], cam[:, 6]
    return KittiObjects(
        name=np.array(list(names), dtype=object),
        truncated=np.zeros(len(b)),
        occluded=np.zeros(len(b), dtype=np.int64),
        alpha=wrap_angle(ry - np.arctan2(x, z)),
        bbox=bbox.reshape(-1, 4),
        dimensions=cam[:, [4, 5, 3]].reshape(-1, 3),  # (l, h, w) columns -> h, w, l
        location=cam[:, :3].reshape(-1, 3),
        rotation_y=ry,
        score=np.asarray(scores, dtype=np.float64).reshape(-1),
    )
