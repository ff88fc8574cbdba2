"""Calibration files written with every simulated frame.

- ``kitti`` domains: the calib of KITTI training frame 000001, a real drive
  (:mod:`cornerpoint3d.geometry.kitti_reference_calib`).
- ``pseudo`` domains (nuScenes/Waymo-like, contract 1): ``R0 = I`` and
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
