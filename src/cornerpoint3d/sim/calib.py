"""Calibration files written with every simulated frame.

- ``kitti`` domains: the calib of KITTI training frame 000001 (a real drive;
  the same text as ``tests/data/real/kitti_object_vis/data/object/training/calib/000001.txt``,
  KITTI data, CC BY-NC-SA 3.0). Its camera is about 0.27 m ahead of the LiDAR and
  0.08 m below it, P2 a 721.5 px focal length for the 1242 x 375 image.
- ``pseudo`` domains (nuScenes/Waymo-like): ``R0 = I`` and
  ``Tr_velo_to_cam = [[0,-1,0,0],[0,0,-1,0],[1,0,0,0]]``, so camera-frame labels are the
  pseudo-camera boxes of ``geometry/frames.py`` with the origin at the points-frame
  origin. P2 uses the KITTI intrinsics without the stereo offset, for 2D boxes of
  objects in front of the pseudo camera.
"""

from __future__ import annotations

import numpy as np

from cornerpoint3d.geometry.calib import KittiCalib

KITTI_CALIB_TEXT = """\
P0: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02 0.000000000000e+00 0.000000000000e+00 7.215377000000e+02 1.728540000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00
P1: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02 -3.875744000000e+02 0.000000000000e+00 7.215377000000e+02 1.728540000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00
P2: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02 4.485728000000e+01 0.000000000000e+00 7.215377000000e+02 1.728540000000e+02 2.163791000000e-01 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 2.745884000000e-03
P3: 7.215377000000e+02 0.000000000000e+00 6.095593000000e+02 -3.395242000000e+02 0.000000000000e+00 7.215377000000e+02 1.728540000000e+02 2.199936000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 2.729905000000e-03
R0_rect: 9.999239000000e-01 9.837760000000e-03 -7.445048000000e-03 -9.869795000000e-03 9.999421000000e-01 -4.278459000000e-03 7.402527000000e-03 4.351614000000e-03 9.999631000000e-01
Tr_velo_to_cam: 7.533745000000e-03 -9.999714000000e-01 -6.166020000000e-04 -4.069766000000e-03 1.480249000000e-02 7.280733000000e-04 -9.998902000000e-01 -7.631618000000e-02 9.998621000000e-01 7.523790000000e-03 1.480755000000e-02 -2.717806000000e-01
Tr_imu_to_velo: 9.999976000000e-01 7.553071000000e-04 -2.035826000000e-03 -8.086759000000e-01 -7.854027000000e-04 9.998898000000e-01 -1.482298000000e-02 3.195559000000e-01 2.024406000000e-03 1.482454000000e-02 9.998881000000e-01 -7.997231000000e-01
"""

PSEUDO_TR_VELO_TO_CAM = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
PSEUDO_P2 = np.array([[721.5377, 0.0, 609.5593, 0.0], [0.0, 721.5377, 172.854, 0.0], [0.0, 0.0, 1.0, 0.0]])


def _parse(text: str) -> KittiCalib:
    rows = {k.strip(): np.array([float(v) for v in rest.split()]) for k, rest in
            (line.split(":", 1) for line in text.splitlines() if line.strip())}
    return KittiCalib(P2=rows["P2"].reshape(3, 4), R0=rows["R0_rect"].reshape(3, 3),
                      Tr_velo_to_cam=rows["Tr_velo_to_cam"].reshape(3, 4))


def domain_calib(camera: str) -> KittiCalib:
    """The calib of a domain whose ``camera`` is ``kitti`` or ``pseudo``."""
    if camera == "kitti":
        return _parse(KITTI_CALIB_TEXT)
    return KittiCalib(P2=PSEUDO_P2.copy(), R0=np.eye(3), Tr_velo_to_cam=PSEUDO_TR_VELO_TO_CAM.copy())


def domain_calib_text(camera: str) -> str:
    """The calib file text (the real KITTI text verbatim for ``kitti``)."""
    if camera == "kitti":
        return KITTI_CALIB_TEXT
    return domain_calib(camera).to_text()
