"""Frames and the conversions between them.

- **LiDAR frame**: x forward, y left, z up; origin at the sensor unless a
  dataset says otherwise (Waymo's vehicle frame has the ground near z = 0).
  Internal boxes ``(x, y, z, l, w, h, yaw)`` live here (see ``boxes.py``).
- **KITTI rectified camera frame**: x right, y down, z forward. KITTI labels give
  the *bottom* centre ``(x, y, z)``, sizes ``(h, w, l)`` and ``ry`` (rotation about
  camera y). Converted through a calib (``calib.py``), only at the I/O edge.
- **Evaluation frame** (camera BEV): the KITTI protocol works on the camera-frame
  BEV plane ``(x_cam, z_cam)``, as the official devkit does. A camera box for
  evaluation is the row ``(x, y, z, l, h, w, ry)`` with ``(x, y, z)`` the bottom
  centre, exactly as a KITTI label stores it (sizes reordered to l, h, w as the
  KITTI evaluators do).
- **Pseudo-camera frame**: targets without a camera (nuScenes/Waymo style) are
  mapped to a camera-like frame with the origin at the sensor:
  ``x_cam = -y``, ``y_cam = -z`` (bottom), ``z_cam = x``, ``ry = -yaw - pi/2``.

The BEV corner of a camera box ``(x, z, l, w, ry)`` at local offset ``(a, b)``
is ``(x + a cos ry + b sin ry, z - a sin ry + b cos ry)``, the devkit's rule.
"""

from __future__ import annotations

import numpy as np

from cornerpoint3d.geometry.boxes import as_boxes, wrap_angle

#: Column layout of an evaluation (camera) box: bottom centre, sizes l/h/w, ry.
CAM_X, CAM_Y, CAM_Z, CAM_L, CAM_H, CAM_W, CAM_RY = range(7)


def yaw_to_ry(yaw: np.ndarray) -> np.ndarray:
    """LiDAR heading -> KITTI rotation_y (``ry = -yaw - pi/2``), wrapped to [-pi, pi)."""
    return wrap_angle(-np.asarray(yaw, dtype=np.float64) - np.pi / 2)


def ry_to_yaw(ry: np.ndarray) -> np.ndarray:
    """KITTI rotation_y -> LiDAR heading (``yaw = -ry - pi/2``), wrapped to [-pi, pi)."""
    return wrap_angle(-np.asarray(ry, dtype=np.float64) - np.pi / 2)


def lidar_to_pseudo_camera(boxes: np.ndarray) -> np.ndarray:
    """LiDAR boxes ``(N, 7)`` -> pseudo-camera evaluation boxes ``(N, 7)``.

    Output rows are ``(x_cam, y_cam, z_cam, l, h, w, ry)`` with ``(x_cam, y_cam,
    z_cam)`` the bottom centre and the origin at the sensor.
    """
    b = as_boxes(boxes)
    out = np.empty_like(b)
    out[:, CAM_X] = -b[:, 1]
    out[:, CAM_Y] = -(b[:, 2] - b[:, 5] / 2)  # camera y points down; bottom face
    out[:, CAM_Z] = b[:, 0]
    out[:, CAM_L] = b[:, 3]
    out[:, CAM_H] = b[:, 5]
    out[:, CAM_W] = b[:, 4]
    out[:, CAM_RY] = yaw_to_ry(b[:, 6])
    return out


def pseudo_camera_to_lidar(cam_boxes: np.ndarray) -> np.ndarray:
    """Inverse of :func:`lidar_to_pseudo_camera`."""
    c = as_boxes(cam_boxes)
    out = np.empty_like(c)
    out[:, 0] = c[:, CAM_Z]
    out[:, 1] = -c[:, CAM_X]
    out[:, 5] = c[:, CAM_H]
    out[:, 2] = -c[:, CAM_Y] + c[:, CAM_H] / 2
    out[:, 3] = c[:, CAM_L]
    out[:, 4] = c[:, CAM_W]
    out[:, 6] = ry_to_yaw(c[:, CAM_RY])
    return out


def camera_bev_boxes(cam_boxes: np.ndarray) -> np.ndarray:
    """Evaluation boxes ``(N, 7)`` -> BEV rows ``(x, z, l, w, ry)`` ``(N, 5)``."""
    c = as_boxes(cam_boxes)
    return c[:, [CAM_X, CAM_Z, CAM_L, CAM_W, CAM_RY]]


def camera_bev_corners(bev: np.ndarray) -> np.ndarray:
    """Corners ``(N, 4, 2)`` of camera BEV boxes ``(x, z, l, w, ry)``.

    Order: local offsets ``(-l/2,-w/2), (-l/2,+w/2), (+l/2,+w/2), (+l/2,-w/2)``
    (the devkit's and the released EdgeHead code's index order), rotated with
    ``x' = a cos + b sin``, ``z' = -a sin + b cos``. In the (x, z) plane this is
    a consistently oriented (clockwise) polygon, which the clipping code handles.
    """
    bev = np.asarray(bev, dtype=np.float64).reshape(-1, 5)
    a = np.array([-0.5, -0.5, 0.5, 0.5])[None] * bev[:, 2:3]
    b = np.array([-0.5, 0.5, 0.5, -0.5])[None] * bev[:, 3:4]
    c, s = np.cos(bev[:, 4:5]), np.sin(bev[:, 4:5])
    x = bev[:, 0:1] + a * c + b * s
    z = bev[:, 1:2] - a * s + b * c
    return np.stack([x, z], -1)
