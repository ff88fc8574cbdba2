"""KITTI calibration (P2, R0_rect, Tr_velo_to_cam) and the camera-box edge.

The calib file holds ``P0..P3`` (3x4), ``R0_rect`` (3x3), ``Tr_velo_to_cam``
(3x4) and ``Tr_imu_to_velo`` (3x4), one ``key: values`` line each. LiDAR points
map to the image by ``P2 @ R0 @ Tr @ [x, y, z, 1]``.

Camera box <-> LiDAR box (the OpenPCDet convention, used by every KITTI tool):
the bottom centre is transformed through the calib, ``z_centre = z_bottom + h/2``
in the LiDAR frame, and ``yaw = -(ry + pi/2)``. The small rotation between the
camera and LiDAR axes is ignored for the heading, as all KITTI tools do, so the
round trip LiDAR -> camera -> LiDAR is exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Tuple, Union

import numpy as np

from cornerpoint3d.errors import InputError
from cornerpoint3d.io_utils import read_text_file
from cornerpoint3d.geometry.boxes import as_boxes, corners_3d
from cornerpoint3d.geometry.frames import ry_to_yaw, yaw_to_ry

#: KITTI image size (width, height) of image_2, the usual value for clipping.
KITTI_IMAGE_SIZE = (1242, 375)


@dataclass
class KittiCalib:
    """The three matrices that matter, as float64 arrays.

    Attributes:
        P2: (3, 4) projection of the rectified camera 2.
        R0: (3, 3) rectifying rotation.
        Tr_velo_to_cam: (3, 4) LiDAR -> reference camera.
    """

    P2: np.ndarray
    R0: np.ndarray
    Tr_velo_to_cam: np.ndarray

    # ------------------------------------------------------------------ I/O
    @classmethod
    def from_file(cls, path: Union[str, Path]) -> "KittiCalib":
        path = Path(path)
        lines = read_text_file(path, "calib file").splitlines()
        values: Dict[str, Tuple[int, np.ndarray]] = {}
        for i, line in enumerate(lines, 1):
            if not line.strip():
                continue
            if ":" not in line:
                raise InputError("expected 'KEY: numbers'", path, i)
            key, rest = line.split(":", 1)
            try:
                arr = np.array([float(v) for v in rest.split()], dtype=np.float64)
            except ValueError:
                raise InputError(f"non-numeric value in '{key.strip()}'", path, i) from None
            if not np.all(np.isfinite(arr)):
                raise InputError(f"non-finite value in '{key.strip()}'", path, i)
            values[key.strip()] = (i, arr)
        aliases = {"R0_rect": ("R0_rect", "R_rect"), "Tr_velo_to_cam": ("Tr_velo_to_cam", "Tr_velo_cam")}

        def get(name: str, size: int) -> np.ndarray:
            for alias in aliases.get(name, (name,)):
                if alias in values:
                    line_no, arr = values[alias]
                    if arr.size != size:
                        raise InputError(f"'{alias}' needs {size} numbers, got {arr.size}", path, line_no)
                    return arr
            raise InputError(f"calib has no '{name}' line", path)

        return cls(P2=get("P2", 12).reshape(3, 4), R0=get("R0_rect", 9).reshape(3, 3),
                   Tr_velo_to_cam=get("Tr_velo_to_cam", 12).reshape(3, 4))

    def to_text(self) -> str:
        """The calib in KITTI text layout (P0/P1/P3 = P2, Tr_imu_to_velo = identity-like)."""
        fmt = lambda a: " ".join(f"{v:.12e}" for v in np.asarray(a).ravel())
        imu = np.hstack([np.eye(3), np.zeros((3, 1))])
        return (
            f"P0: {fmt(self.P2)}\nP1: {fmt(self.P2)}\nP2: {fmt(self.P2)}\nP3: {fmt(self.P2)}\n"
            f"R0_rect: {fmt(self.R0)}\nTr_velo_to_cam: {fmt(self.Tr_velo_to_cam)}\n"
            f"Tr_imu_to_velo: {fmt(imu)}\n"
        )

    # ----------------------------------------------------------- transforms
    @property
    def lidar_to_rect_matrix(self) -> np.ndarray:
        """(4, 4) homogeneous LiDAR -> rectified camera."""
        m = np.eye(4)
        m[:3, :4] = self.R0 @ self.Tr_velo_to_cam
        return m

    def lidar_to_rect(self, pts: np.ndarray) -> np.ndarray:
        """Points ``(N, 3)`` LiDAR -> rectified camera."""
        p = np.asarray(pts, dtype=np.float64)[:, :3]
        m = self.lidar_to_rect_matrix
        return p @ m[:3, :3].T + m[:3, 3]

    def rect_to_lidar(self, pts: np.ndarray) -> np.ndarray:
        """Points ``(N, 3)`` rectified camera -> LiDAR."""
        p = np.asarray(pts, dtype=np.float64)[:, :3]
        m = np.linalg.inv(self.lidar_to_rect_matrix)
        return p @ m[:3, :3].T + m[:3, 3]

    def rect_to_image(self, pts: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Project rectified-camera points ``(N, 3)``; returns pixels ``(N, 2)`` and depth ``(N,)``."""
        p = np.asarray(pts, dtype=np.float64)[:, :3]
        hom = np.hstack([p, np.ones((len(p), 1))]) @ self.P2.T
        depth = hom[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = hom[:, :2] / depth[:, None]
        return uv, depth

    def lidar_to_image(self, pts: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        return self.rect_to_image(self.lidar_to_rect(pts))

    # -------------------------------------------------------------- boxes
    def lidar_boxes_to_camera(self, boxes: np.ndarray) -> np.ndarray:
        """LiDAR boxes ``(N, 7)`` -> KITTI camera boxes ``(N, 7)`` = ``(x, y, z, l, h, w, ry)``,
        ``(x, y, z)`` the bottom centre in the rectified camera frame."""
        b = as_boxes(boxes)
        bottom = b[:, :3].copy()
        bottom[:, 2] -= b[:, 5] / 2
        xyz = self.lidar_to_rect(bottom)
        return np.column_stack([xyz, b[:, 3], b[:, 5], b[:, 4], yaw_to_ry(b[:, 6])])

    def camera_boxes_to_lidar(self, cam: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`lidar_boxes_to_camera`."""
        c = as_boxes(cam)
        xyz = self.rect_to_lidar(c[:, :3])
        xyz[:, 2] += c[:, 4] / 2
        return np.column_stack([xyz, c[:, 3], c[:, 5], c[:, 4], ry_to_yaw(c[:, 6])])

    def lidar_boxes_to_image_boxes(self, boxes: np.ndarray,
                                   image_size: Tuple[int, int] = KITTI_IMAGE_SIZE) -> Tuple[np.ndarray, np.ndarray]:
        """2D boxes ``(N, 4)`` = (x1, y1, x2, y2) from projecting the 3D corners with P2.

        Returns the boxes clipped to the image and the unclipped boxes (for
        truncation). Corners behind the camera are handled by clamping their
        depth to 0.1 m, as box projection utilities in the field do.
        """
        b = as_boxes(boxes)
        if len(b) == 0:
            return np.zeros((0, 4)), np.zeros((0, 4))
        c3 = corners_3d(b).reshape(-1, 3)
        rect = self.lidar_to_rect(c3)
        rect[:, 2] = np.maximum(rect[:, 2], 0.1)
        uv, _ = self.rect_to_image(rect)
        uv = uv.reshape(len(b), 8, 2)
        raw = np.column_stack([uv[..., 0].min(1), uv[..., 1].min(1), uv[..., 0].max(1), uv[..., 1].max(1)])
        w, h = image_size
        clipped = raw.copy()
        clipped[:, [0, 2]] = np.clip(clipped[:, [0, 2]], 0, w - 1)
        clipped[:, [1, 3]] = np.clip(clipped[:, [1, 3]], 0, h - 1)
        return clipped, raw
