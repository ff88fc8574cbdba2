"""nuScenes LiDAR sweeps and boxes, through the official ``nuscenes-devkit`` (optional extra).

Points
------
A ``LIDAR_TOP`` sweep ``*.pcd.bin`` is float32 ``N x 5``: x, y, z (sensor frame:
x right-forward as mounted, z up), intensity 0..255, ring index 0..31.
:func:`read_nuscenes_sweep` returns ``(N, 5)`` float32 with the **intensity
divided by 255** (so it lies in [0, 1] like KITTI reflectance and the sim
domains) and the ring index unchanged. The devkit's
``LidarPointCloud.from_file`` reads the same file but keeps only the first four
columns, unscaled; :func:`devkit_points` wraps it (tests check both agree).

Boxes
-----
A devkit ``Box`` has ``center`` (the geometric centre), ``wlh`` = (width,
length, height) and an ``orientation`` quaternion whose local x axis is the
heading. Our box is ``(x, y, z, l, w, h, yaw)`` with ``l = wlh[1]``,
``w = wlh[0]``, ``h = wlh[2]`` and ``yaw`` the angle of the rotated local x axis
projected on the ground plane (``atan2(R[1, 0], R[0, 0])``); roll and pitch,
tiny in the sensor frame, are dropped.

:class:`NuScenesDataset` serves ``FrameSample`` objects from a devkit ``NuScenes``
database (boxes in the ``LIDAR_TOP`` frame via ``get_sample_data``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, List, Sequence, Tuple, Union

import numpy as np

from cornerpoint3d.data.formats.velodyne import read_points_bin
from cornerpoint3d.data.sample import META_DOMAIN, META_POINTS_FILE, META_SOURCE, FrameSample
from cornerpoint3d.errors import MissingDependencyError
from cornerpoint3d.geometry.boxes import as_boxes, wrap_angle

PathLike = Union[str, Path]

#: float32 values per point in a nuScenes ``.pcd.bin`` sweep.
NUSCENES_POINT_FEATURES = 5
#: Raw intensity is 0..255; we serve intensity * this.
INTENSITY_SCALE = 1.0 / 255.0


def require_devkit() -> Any:
    """Import ``nuscenes`` or raise :class:`MissingDependencyError` saying how to install it."""
    try:
        from nuscenes.utils import data_classes
    except ImportError as e:
        raise MissingDependencyError(f"the nuScenes reader needs the official nuscenes-devkit "
                                     f"(pip install nuscenes-devkit): {e}") from None
    return data_classes


def read_nuscenes_sweep(path: PathLike) -> np.ndarray:
    """``(N, 5)`` float32: x, y, z, intensity / 255, ring index (see the module doc)."""
    points = read_points_bin(path, NUSCENES_POINT_FEATURES)
    points[:, 3] *= np.float32(INTENSITY_SCALE)
    return points


def devkit_points(path: PathLike) -> np.ndarray:
    """The devkit's own reading: ``LidarPointCloud.from_file(path).points.T`` ``(N, 4)`` (raw intensity)."""
    data_classes = require_devkit()
    return data_classes.LidarPointCloud.from_file(str(path)).points.T.astype(np.float32)


def devkit_box_to_array(box: Any) -> np.ndarray:
    """One devkit ``Box`` -> our ``(7,)`` box in the box's frame (see the module doc)."""
    r = np.asarray(box.rotation_matrix, dtype=np.float64)
    w, l, h = (float(v) for v in box.wlh)
    x, y, z = (float(v) for v in box.center)
    return np.array([x, y, z, l, w, h, float(wrap_angle(np.arctan2(r[1, 0], r[0, 0])))])


def devkit_boxes_to_arrays(boxes: Sequence[Any]) -> Tuple[np.ndarray, np.ndarray]:
    """Devkit ``Box`` list -> ``(M, 7)`` boxes and ``(M,)`` names (the box's ``name``, a category)."""
    if not boxes:
        return np.zeros((0, 7)), np.zeros(0, dtype=object)
    return (np.stack([devkit_box_to_array(b) for b in boxes]),
            np.array([str(b.name) for b in boxes], dtype=object))


def array_to_devkit_boxes(boxes: np.ndarray, names: Sequence[str]) -> List[Any]:
    """Our ``(M, 7)`` boxes -> devkit ``Box`` objects (yaw about +z)."""
    data_classes = require_devkit()
    from pyquaternion import Quaternion

    out = []
    for b, name in zip(as_boxes(boxes), names):
        out.append(data_classes.Box(center=b[:3].tolist(), size=[b[4], b[3], b[5]],
                                    orientation=Quaternion(axis=[0.0, 0.0, 1.0], angle=float(b[6])),
                                    name=str(name)))
    return out


class NuScenesDataset:
    """Key frames of a nuScenes database as :class:`FrameSample` (LIDAR_TOP frame).

    Args:
        nusc: a devkit ``NuScenes`` object (``NuScenes(version, dataroot)``).
        sample_tokens: the key frames to serve (default: every sample, database order).

    Points are :func:`read_nuscenes_sweep` (one sweep, ``N x 5``); boxes and
    names come from ``nusc.get_sample_data`` (category names such as
    ``vehicle.car``, mapped by the data integration's class map).
    """

    def __init__(self, nusc: Any, sample_tokens: Sequence[str] | None = None):
        require_devkit()
        self.nusc = nusc
        self._tokens = list(sample_tokens) if sample_tokens is not None else [s["token"] for s in nusc.sample]

    @property
    def frame_ids(self) -> List[str]:
        return list(self._tokens)

    def __len__(self) -> int:
        return len(self._tokens)

    def __getitem__(self, index: int) -> FrameSample:
        token = self._tokens[index]
        sample = self.nusc.get("sample", token)
        lidar_token = sample["data"]["LIDAR_TOP"]
        path, boxes, _ = self.nusc.get_sample_data(lidar_token)
        arr, names = devkit_boxes_to_arrays(boxes)
        meta = {META_SOURCE: str(getattr(self.nusc, "dataroot", "")), META_DOMAIN: "nuscenes",
                META_POINTS_FILE: str(path)}
        return FrameSample(frame_id=token, points=read_nuscenes_sweep(path), gt_boxes=arr, gt_names=names,
                           calib=None, meta=meta)
