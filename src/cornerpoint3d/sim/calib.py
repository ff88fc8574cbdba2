"""Calibration files written with every simulated frame.

- ``kitti`` domains: the calib of KITTI training frame 000001, a real drive
  (:mod:`cornerpoint3d.geometry.kitti_reference_calib`; the same text as
  ``tests/data/real/kitti_object_vis/data/object/training/calib/000001.txt``, KITTI data,
  CC BY-NC-SA 3.0). Its camera is about 0.27 m ahead of the LiDAR and 0.08 m below it, P2 a
  721.5 px focal length for the 1242 x 375 image.
- ``pseudo`` domains (nuScenes/Waymo-like): ``R0 = I`` and
  ``Tr_velo_to_cam = [[0,-1,0,0],[0,0,-1,0],[1,0,0,0]]``, so camera-frame labels are the
  pseudo-camera boxes of ``geometry/frames.py`` with the origin at the points-frame
  origin. P2 uses the KITTI intrinsics without the stereo offset, for 2D boxes of
  objects in front of the pseudo camera.
"""

from __future__ import annotations

import numpy as np

from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.geometry.kitti_reference_calib import KITTI_CALIB_TEXT, kitti_reference_calib

PSEUDO_TR_VELO_TO_CAM = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
PSEUDO_P2 = np.array([[721.5377, 0.0, 609.5593, 0.0], [0.0, 721.5377, 172.854, 0.0], [0.0, 0.0, 1.0, 0.0]])


def domain_calib(camera: str) -> KittiCalib:
    """The calib of a domain whose ``camera`` is ``kitti`` or ``pseudo``."""
    if camera == "kitti":
        return kitti_reference_calib()
    return KittiCalib(P2=PSEUDO_P2.copy(), R0=np.eye(3), Tr_velo_to_cam=PSEUDO_TR_VELO_TO_CAM.copy())


def domain_calib_text(camera: str) -> str:
    """The calib file text (the real KITTI text verbatim for ``kitti``)."""
    if camera == "kitti":
        return KITTI_CALIB_TEXT
    return domain_calib(camera).to_text()
