"""Statistics of a dataset in the KITTI layout (simulated or real): what ``sim stats`` prints.

Reads ``velodyne``, ``label_2`` and ``calib`` of every frame (or the first
``max_frames``) and reports points per frame, label counts per class, the car
size means, the occlusion histogram of labelled objects and the median number
of LiDAR points inside car boxes per distance bin (horizontal distance from the
sensor; ``domain.json`` gives the sensor position, else the origin).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from cornerpoint3d.data.formats.kitti import read_kitti_file
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.boxes import points_in_boxes
from cornerpoint3d.geometry.calib import KittiCalib

DISTANCE_BINS = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0)
#: Boxes are grown by this much (m) when counting their points: simulated labels are the tight
#: box of the shape, so range noise (2 cm) puts about half of the near-face returns just outside it.
BOX_POINT_MARGIN = 0.05


@dataclass
class DatasetStats:
    frames: int
    points_per_frame: Dict[str, float]
    label_counts: Dict[str, int]
    labels_per_frame: Dict[str, float]
    car_size_mean: Optional[List[float]]
    car_size_std: Optional[List[float]]
    occlusion_histogram: List[int]
    car_points_by_distance: List[Dict[str, float]] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def read_points(path: Path) -> np.ndarray:
    """``(N, 4)`` float32 points of a KITTI velodyne file."""
    try:
        raw = np.fromfile(path, dtype="<f4")
    except OSError as e:
        raise InputError(f"cannot read points: {e}", path) from None
    if raw.size % 4:
        raise InputError(f"point file size is not a multiple of 4 floats ({raw.size} floats)", path)
    return raw.reshape(-1, 4)


def points_per_box(points: np.ndarray, boxes: np.ndarray, margin: float = BOX_POINT_MARGIN) -> np.ndarray:
    """Points ``(M,)`` inside each box ``(M, 7)`` grown by ``margin``, with a cheap BEV crop per box first."""
    out = np.zeros(len(boxes), dtype=np.int64)
    for k, b in enumerate(boxes):
        r = 0.5 * np.hypot(b[3], b[4]) + margin
        near = (np.abs(points[:, 0] - b[0]) <= r) & (np.abs(points[:, 1] - b[1]) <= r)
        out[k] = int(points_in_boxes(points[near], b[None], margin=margin)[:, 0].sum())
    return out


def frame_ids(root: Path) -> List[str]:
    label_dir = root / "training" / "label_2"
    if not label_dir.is_dir():
        raise InputError("no training/label_2 folder: not a dataset in the KITTI layout", root)
    return sorted(p.stem for p in label_dir.glob("*.txt"))


def dataset_stats(root: Path, max_frames: Optional[int] = None) -> DatasetStats:
    root = Path(root)
    ids = frame_ids(root)
    if max_frames is not None:
        ids = ids[:max_frames]
    if not ids:
        raise InputError("the dataset has no frames", root)
    sensor_xy = np.zeros(2)
    dj = root / "domain.json"
    if dj.exists():
        try:
            sensor_xy = np.asarray(json.loads(dj.read_text())["sensor"]["position_in_points_frame"][:2], float)
        except (ValueError, KeyError, TypeError):
            pass
    n_points: List[int] = []
    counts: Dict[str, int] = {}
    sizes: List[np.ndarray] = []
    occl = np.zeros(4, dtype=np.int64)
    car_d: List[float] = []
    car_n: List[int] = []
    for fid in ids:
        pts = read_points(root / "training" / "velodyne" / f"{fid}.bin")
        objs = read_kitti_file(root / "training" / "label_2" / f"{fid}.txt")
        calib = KittiCalib.from_file(root / "training" / "calib" / f"{fid}.txt")
        n_points.append(len(pts))
        objs = objs.select(objs.name != "DontCare")
        for name in objs.name:
            counts[str(name)] = counts.get(str(name), 0) + 1
        occl += np.bincount(np.clip(objs.occluded, 0, 3), minlength=4)
        cars = objs.select(objs.name == "Car")
        if len(cars):
            boxes = calib.camera_boxes_to_lidar(cars.camera_boxes())
            sizes.append(boxes[:, 3:6])
            car_d.extend(np.hypot(boxes[:, 0] - sensor_xy[0], boxes[:, 1] - sensor_xy[1]).tolist())
            car_n.extend(points_per_box(pts, boxes).tolist())
    n = np.asarray(n_points, dtype=np.float64)
    size_arr = np.concatenate(sizes) if sizes else np.zeros((0, 3))
    d, cn = np.asarray(car_d), np.asarray(car_n)
    by_dist = []
    for lo, hi in zip(DISTANCE_BINS, DISTANCE_BINS[1:] + (np.inf,)):
        m = (d >= lo) & (d < hi)
        if m.any():
            by_dist.append({"from": lo, "to": float(hi), "cars": int(m.sum()), "median_points": float(np.median(cn[m])),
                            "mean_points": float(cn[m].mean()), "zero_point_share": float((cn[m] == 0).mean())})
    return DatasetStats(
        frames=len(ids),
        points_per_frame={"mean": float(n.mean()), "median": float(np.median(n)), "min": float(n.min()), "max": float(n.max())},
        label_counts=dict(sorted(counts.items())),
        labels_per_frame={k: v / len(ids) for k, v in sorted(counts.items())},
        car_size_mean=size_arr.mean(0).round(4).tolist() if len(size_arr) else None,
        car_size_std=size_arr.std(0).round(4).tolist() if len(size_arr) else None,
        occlusion_histogram=occl.tolist(),
        car_points_by_distance=by_dist,
    )


def format_stats(s: DatasetStats) -> str:
    p = s.points_per_frame
    lines = [f"frames: {s.frames}",
             f"points/frame: mean {p['mean']:.0f}  median {p['median']:.0f}  min {p['min']:.0f}  max {p['max']:.0f}",
             "labels:  " + "  ".join(f"{k} {v} ({s.labels_per_frame[k]:.2f}/frame)" for k, v in s.label_counts.items())]
    if s.car_size_mean is not None:
        lines.append("car size l/w/h: mean " + "/".join(f"{v:.2f}" for v in s.car_size_mean)
                     + "  std " + "/".join(f"{v:.2f}" for v in s.car_size_std))
    lines.append("occlusion 0/1/2/3: " + "/".join(str(v) for v in s.occlusion_histogram))
    if s.car_points_by_distance:
        lines.append(f"{'distance (m)':>14} {'cars':>6} {'median pts':>11} {'mean pts':>9} {'0-point':>8}")
        for row in s.car_points_by_distance:
            hi = "inf" if not np.isfinite(row["to"]) else f"{row['to']:.0f}"
            lines.append(f"{row['from']:>8.0f}-{hi:<5} {row['cars']:>6} {row['median_points']:>11.0f} "
                         f"{row['mean_points']:>9.1f} {row['zero_point_share']:>8.2f}")
    return "\n".join(lines)
