"""KITTI label rows for a simulated frame.

Rules (domain ``labels`` section, see ``sim/config.py``):

- **Which objects**: horizontal distance from the sensor <= ``max_range``; at least
  ``min_points`` LiDAR points, unless closer than ``keep_unseen_within`` and not
  hidden (KITTI: annotators labelled from the image, so objects without LiDAR
  points are kept up to 70 m when the camera could see them; "hidden" means that
  LiDAR rays would reach the object if it stood alone but every one of them is
  stopped by something in front, which blocks the camera 0.27 m away as well;
  an object too small or too far to catch any ray is kept). nuScenes and Waymo:
  boxes with no point are dropped, as the nuScenes infos and Waymo's LiDAR-made
  labels do. With ``fov_only``, only objects inside the image
  (box centre at depth > 0.5 m, projected 2D box at least 1 px wide and high after
  clipping, truncation <= 0.95). With ``dontcare``, objects inside the image that
  are not labelled become ``DontCare`` rows with their 2D box.
- **3D box**: the tight box of the shape, through the calib
  (``KittiCalib.lidar_boxes_to_camera``): bottom centre in the rectified camera frame.
- **alpha** = ``ry - atan2(x, z)`` of the bottom centre in the camera frame, wrapped to [-pi, pi).
- **2D box and truncation**: the 3D corners projected with P2 and clipped to the
  1242 x 375 image (``lidar_boxes_to_image_boxes``); truncation = 1 - clipped area / unclipped
  area. For the pseudo camera (nuScenes/Waymo-like) there is no real image: objects with
  every corner in front of the pseudo camera (depth > 0.1 m) and a non-degenerate clipped box
  get that box; all others get the placeholder ``0 0 50 50`` (so that a 2D-height filter of
  the KITTI protocol never drops them); truncation is always 0.
- **occlusion** from the ray-cast visible fraction ``f`` = rays whose first hit is the
  object / rays that would hit it if it stood alone (self-occlusion is in both):
  ``f >= 0.8`` -> 0 (fully visible), ``0.4 <= f < 0.8`` -> 1 (partly), ``0 < f < 0.4`` -> 2
  (largely occluded), ``f = 0`` -> 3 (unknown: no LiDAR ray reaches it).
"""

from __future__ import annotations

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.geometry.boxes import corners_3d, wrap_angle
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE, KittiCalib
from cornerpoint3d.sim.config import DomainConfig
from cornerpoint3d.sim.frame import SimFrame

#: Visible-fraction thresholds of occlusion levels 0 and 1 (see the module docstring).
OCCLUSION_THRESHOLDS = (0.8, 0.4)
PLACEHOLDER_BBOX = (0.0, 0.0, 50.0, 50.0)


def occlusion_levels(visible_fraction: np.ndarray) -> np.ndarray:
    """KITTI occlusion level ``(M,)`` 0-3 from the visible fraction ``(M,)``."""
    f = np.asarray(visible_fraction, dtype=np.float64)
    return np.select([f >= OCCLUSION_THRESHOLDS[0], f >= OCCLUSION_THRESHOLDS[1], f > 0], [0, 1, 2], 3).astype(np.int64)


def frame_labels(cfg: DomainConfig, calib: KittiCalib, frame: SimFrame) -> KittiObjects:
    """The label rows of ``frame`` (labelled objects first, then DontCare rows)."""
    lab = cfg.labels
    boxes = frame.boxes
    m = len(boxes)
    if m == 0:
        return KittiObjects.empty()
    cam = calib.lidar_boxes_to_camera(boxes)
    clipped, raw = calib.lidar_boxes_to_image_boxes(boxes, KITTI_IMAGE_SIZE)
    area = lambda b: np.maximum(b[:, 2] - b[:, 0], 0) * np.maximum(b[:, 3] - b[:, 1], 0)
    truncation = np.clip(1.0 - area(clipped) / np.maximum(area(raw), 1e-9), 0.0, 1.0)
    centre_depth = calib.lidar_to_rect(boxes[:, :3])[:, 2]
    w_px, h_px = clipped[:, 2] - clipped[:, 0], clipped[:, 3] - clipped[:, 1]
    in_image = (centre_depth > 0.5) & (w_px >= 1) & (h_px >= 1) & (truncation <= 0.95)

    dist = np.hypot(boxes[:, 0] - frame.sensor_position[0], boxes[:, 1] - frame.sensor_position[1])
    hidden = (frame.unoccluded_rays > 0) & (frame.visible_fraction <= 0)
    seen = (frame.num_points >= lab.min_points) | ((dist <= lab.keep_unseen_within) & ~hidden)
    keep = (dist <= lab.max_range) & seen
    if lab.fov_only:
        keep &= in_image

    if cfg.camera == "pseudo":
        corners_front = _all_corners_in_front(calib, boxes)
        good = corners_front & (w_px >= 1) & (h_px >= 1)
        bbox = np.where(good[:, None], clipped, np.array(PLACEHOLDER_BBOX)[None])
        truncation = np.zeros(m)
    else:
        bbox = clipped
    alpha = wrap_angle(cam[:, 6] - np.arctan2(cam[:, 0], cam[:, 2]))
    idx = np.flatnonzero(keep)
    objs = KittiObjects(
        name=frame.names[idx].astype(object),
        truncated=truncation[idx],
        occluded=occlusion_levels(frame.visible_fraction)[idx],
        alpha=alpha[idx],
        bbox=bbox[idx],
        dimensions=cam[idx][:, [4, 5, 3]],  # h, w, l
        location=cam[idx, :3],
        rotation_y=cam[idx, 6],
    )
    if lab.dontcare and cfg.camera == "kitti":
        dc = np.flatnonzero(in_image & ~keep)
        if len(dc):
            k = len(dc)
            objs = _concat(objs, KittiObjects(
                name=np.array(["DontCare"] * k, dtype=object), truncated=np.full(k, -1.0),
                occluded=np.full(k, -1, dtype=np.int64), alpha=np.full(k, -10.0), bbox=clipped[dc],
                dimensions=np.full((k, 3), -1.0), location=np.full((k, 3), -1000.0), rotation_y=np.full(k, -10.0)))
    return objs


def _all_corners_in_front(calib: KittiCalib, boxes: np.ndarray) -> np.ndarray:
    c = corners_3d(boxes).reshape(-1, 3)
    depth = calib.lidar_to_rect(c)[:, 2].reshape(len(boxes), 8)
    return (depth > 0.1).all(axis=1)


def _concat(a: KittiObjects, b: KittiObjects) -> KittiObjects:
    return KittiObjects(
        name=np.concatenate([a.name, b.name]), truncated=np.concatenate([a.truncated, b.truncated]),
        occluded=np.concatenate([a.occluded, b.occluded]), alpha=np.concatenate([a.alpha, b.alpha]),
        bbox=np.concatenate([a.bbox, b.bbox]), dimensions=np.concatenate([a.dimensions, b.dimensions]),
        location=np.concatenate([a.location, b.location]), rotation_y=np.concatenate([a.rotation_y, b.rotation_y]))
