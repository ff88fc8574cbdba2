"""Box conventions, frames, KITTI calib, corners, rotated IoU and the closer-surface gap."""

from cornerpoint3d.geometry.boxes import (  # noqa: F401
    BOX_DIM, CORNER_NAMES, as_boxes, corners_3d, corners_bev, nearest_corner,
    count_points_in_boxes, nearest_corner_index, points_in_boxes, wrap_angle,
)
from cornerpoint3d.geometry.calib import KittiCalib  # noqa: F401
