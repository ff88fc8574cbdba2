"""Waymo Open Dataset as OpenPCDet's converter writes it (``waymo_processed_data``).

Layout::

    ROOT/waymo_processed_data/<sequence>/<sample_idx:04d>.npy   float32 (N, 6)
    ROOT/waymo_infos_<split>.pkl                               list of per-frame info dicts

Point columns (OpenPCDet ``waymo_utils.save_lidar_points``): x, y, z (vehicle
frame, ground near z = 0), intensity, elongation, NLZ flag. As OpenPCDet's
loader does, points with NLZ flag != -1 (inside a no-label zone) are dropped,
and the raw intensity is squashed with ``tanh`` into [0, 1); served points are
``(N, 5)``: x, y, z, tanh(intensity), elongation.

Info dict keys used: ``point_cloud.lidar_sequence``, ``point_cloud.sample_idx``,
``frame_id``, and ``annos`` with ``name`` (Vehicle/Pedestrian/Cyclist/Sign),
``gt_boxes_lidar`` ``(M, >=7)`` = ``(x, y, z centre, l, w, h, heading, ...)`` (extra
columns, the speed, are ignored). The info pickles are read with the restricted
unpickler (``safe_pickle``): numpy arrays and builtin containers only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np

from cornerpoint3d.data.formats.safe_pickle import load_restricted
from cornerpoint3d.data.formats.velodyne import check_finite_points
from cornerpoint3d.data.sample import META_DOMAIN, META_POINTS_FILE, META_SOURCE, FrameSample
from cornerpoint3d.errors import InputError

PathLike = Union[str, Path]

PROCESSED_DIR = "waymo_processed_data"
#: Columns stored by the converter.
STORED_COLUMNS = ("x", "y", "z", "intensity", "elongation", "nlz_flag")
#: Columns served: the stored ones without the NLZ flag.
SERVED_FEATURES = 5
#: The NLZ flag value of points outside every no-label zone.
OUTSIDE_NLZ = -1


def read_waymo_points(path: PathLike) -> np.ndarray:
    """``(N, 5)`` float32 points of one processed frame (NLZ points dropped, intensity tanh-ed)."""
    path = Path(path)
    try:
        raw = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError("points file not found", path) from None
    except (OSError, ValueError) as e:
        raise InputError(f"not a readable .npy points file: {e}", path) from None
    if raw.ndim != 2 or raw.shape[1] != len(STORED_COLUMNS):
        raise InputError(f"expected an (N, {len(STORED_COLUMNS)}) array {STORED_COLUMNS}, got shape "
                         f"{raw.shape}", path)
    if not np.issubdtype(raw.dtype, np.floating):
        raise InputError(f"expected float points, got dtype {raw.dtype}", path)
    pts = raw.astype(np.float32)
    check_finite_points(pts, path)
    pts = pts[pts[:, 5] == OUTSIDE_NLZ, :SERVED_FEATURES]
    pts[:, 3] = np.tanh(pts[:, 3])
    return np.ascontiguousarray(pts)


def _field(mapping: Any, key: str, path: Path, where: str) -> Any:
    if not isinstance(mapping, dict) or key not in mapping:
        raise InputError(f"{where}: missing key '{key}'", path)
    return mapping[key]


class WaymoProcessedDataset:
    """Frames of OpenPCDet-processed Waymo data.

    Args:
        root: the folder holding ``waymo_processed_data/`` and the info pickles.
        info_file: the info pickle, relative to ``root`` (e.g. ``waymo_infos_val.pkl``) or absolute.
        sampled_interval: keep every n-th info (OpenPCDet's SAMPLED_INTERVAL; ST3D: 5 for test).
        processed_dir: the points folder name under ``root``.
    """

    def __init__(self, root: PathLike, info_file: PathLike, sampled_interval: int = 1,
                 processed_dir: str = PROCESSED_DIR):
        self.root = Path(root)
        self.info_path = Path(info_file) if Path(info_file).is_absolute() else self.root / info_file
        infos = load_restricted(self.info_path)
        if not isinstance(infos, list):
            raise InputError(f"expected a list of frame infos, got {type(infos).__name__}", self.info_path)
        if sampled_interval < 1:
            raise ValueError("sampled_interval must be >= 1")
        self.infos: List[Dict[str, Any]] = infos[::sampled_interval]
        self.data_dir = self.root / processed_dir
        self._paths = [self._points_path(i, info) for i, info in enumerate(self.infos)]

    def _points_path(self, index: int, info: Any) -> Path:
        where = f"info {index}"
        pc = _field(info, "point_cloud", self.info_path, where)
        seq = _field(pc, "lidar_sequence", self.info_path, where + ".point_cloud")
        idx = _field(pc, "sample_idx", self.info_path, where + ".point_cloud")
        if not isinstance(seq, str) or "/" in seq or seq in ("", ".", ".."):
            raise InputError(f"{where}: bad lidar_sequence {seq!r}", self.info_path)
        if isinstance(idx, bool) or not isinstance(idx, (int, np.integer)) or idx < 0:
            raise InputError(f"{where}: bad sample_idx {idx!r}", self.info_path)
        return self.data_dir / seq / f"{int(idx):04d}.npy"

    @property
    def frame_ids(self) -> List[str]:
        return [str(info.get("frame_id", p.parent.name + "_" + p.stem)) for info, p in zip(self.infos, self._paths)]

    def __len__(self) -> int:
        return len(self.infos)

    def __getitem__(self, index: int) -> FrameSample:
        info, path = self.infos[index], self._paths[index]
        boxes, names = self._annotations(index, info)
        meta = {META_SOURCE: str(self.root), META_DOMAIN: "waymo", META_POINTS_FILE: str(path)}
        return FrameSample(frame_id=self.frame_ids[index], points=read_waymo_points(path), gt_boxes=boxes,
                           gt_names=names, calib=None, meta=meta)

    def _annotations(self, index: int, info: Dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        annos: Optional[Dict[str, Any]] = info.get("annos")
        if annos is None:
            return np.zeros((0, 7)), np.zeros(0, dtype=object)
        where = f"info {index}.annos"
        names = np.asarray(_field(annos, "name", self.info_path, where)).astype(str).astype(object)
        boxes = np.asarray(_field(annos, "gt_boxes_lidar", self.info_path, where), dtype=np.float64)
        if boxes.size == 0:
            boxes = boxes.reshape(0, 7)
        if boxes.ndim != 2 or boxes.shape[1] < 7 or len(boxes) != len(names):
            raise InputError(f"{where}: gt_boxes_lidar must be (M, >=7) with one row per name, got "
                             f"{boxes.shape} for {len(names)} names", self.info_path)
        boxes = boxes[:, :7].copy()
        if not np.all(np.isfinite(boxes)) or np.any(boxes[:, 3:6] <= 0):
            raise InputError(f"{where}: gt_boxes_lidar has non-finite values or non-positive sizes",
                             self.info_path)
        return boxes, names
