"""One frame as the data layer hands it on: points and LiDAR-frame boxes.

This is the contract between ``data`` (readers, transforms, augmentation) and
everything downstream (voxelization, models, metrics). All arrays are numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Dict, Optional

import numpy as np

from cornerpoint3d.geometry.calib import KittiCalib

# Keys of ``FrameSample.meta`` set by the data layer (use these names, not literals).
#: ``str``: the dataset root (or source file) the frame came from.
META_SOURCE = "source"
#: ``str | None``: the ``domain.json`` name of the dataset, if any.
META_DOMAIN = "domain"
#: ``KittiObjects``: the frame's full label as read (camera frame, DontCare rows included),
#: for evaluation. Not updated by transforms: it describes the frame as it is on disk.
META_LABELS = "labels"
#: ``str``: the points file.
META_POINTS_FILE = "points_file"
#: ``float``: the ground z-shift added to points and boxes by the data integration (0 if none).
META_Z_SHIFT = "z_shift"
#: ``list[str]``: names of the transforms applied, in order.
META_APPLIED = "applied_transforms"


@dataclass
class FrameSample:
    """One LiDAR frame.

    Attributes:
        frame_id: the frame's name (``"000123"``).
        points: ``(P, F)`` float32, LiDAR frame; columns 0-2 are x, y, z, the rest
            are features (intensity in [0, 1] first, if any). ``F`` is declared by
            the reader.
        gt_boxes: ``(M, 7)`` float64 boxes ``(x, y, z, l, w, h, yaw)`` (``geometry.boxes``).
        gt_names: ``(M,)`` object array of class names after class mapping.
        calib: the KITTI calib when the frame has one (KITTI layout), else ``None``.
        meta: free-form provenance (dataset root, domain, applied z-shift, ...).
    """

    frame_id: str
    points: np.ndarray
    gt_boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    gt_names: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=object))
    calib: Optional[KittiCalib] = None
    meta: Dict[str, Any] = field(default_factory=dict)

    def with_(self, **changes: Any) -> "FrameSample":
        """A copy with some fields replaced (transforms never mutate their input)."""
        return replace(self, **changes)
