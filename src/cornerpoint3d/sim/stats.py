"""Statistics of a dataset in the KITTI layout (simulated or real): what ``sim stats`` prints.

Reads ``velodyne``, ``label_2`` and ``calib`` of every frame (or the first
``max_frames``) and reports points per frame, label counts per class, the size
distribution (mean, std, 5/50/95th percentiles) of the dataset's vehicle class
(KITTI ``Car``, nuScenes ``car``, Waymo ``Vehicle``: the class the data
integration maps to ``Car``), the occlusion histogram of labelled objects and the
median number of LiDAR points inside vehicle boxes per distance bin (horizontal
distance from the sensor; ``domain.json`` gives the sensor position, else the origin).

For the three built-in domains the vehicle statistics are set beside the
published figures of the real dataset (:data:`PUBLISHED_VEHICLE_STATS`) and each
is checked against :data:`TOLERANCE` (:func:`compare_with_published`).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from cornerpoint3d.data.formats.kitti import read_kitti_file
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.boxes import points_in_boxes
from cornerpoint3d.geometry.calib import KittiCalib

DISTANCE_BINS = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0)
PERCENTILES = (5, 50, 95)


@dataclass(frozen=True)
class PublishedVehicleStats:
    """Published label statistics of a real dataset's vehicle class (sizes l, w, h in metres)."""

    label: str
    mean: Tuple[float, float, float]
    std: Tuple[float, float, float]
    median: Optional[Tuple[float, float, float]]
    per_frame: float
    source: str


#: The real datasets' vehicle labels (PJLab-ADG/3DTrans docs/STATISTICAL_RESULTS.md; KITTI:
#: 28,742 Car boxes in the camera view, nuScenes: 339,949 car boxes, Waymo: 4.78 M Vehicle
#: boxes all around). Keyed by the domain name of ``domain.json``.
PUBLISHED_VEHICLE_STATS: Dict[str, PublishedVehicleStats] = {
    "kitti": PublishedVehicleStats("Car", (3.88, 1.63, 1.53), (0.43, 0.10, 0.14), None, 3.8,
                                   "3DTrans, KITTI Car (camera view)"),
    "nuscenes": PublishedVehicleStats("car", (4.63, 1.96, 1.74), (0.47, 0.19, 0.25), None, 12.1,
                                      "3DTrans, nuScenes car (cars, vans, SUVs; no mirrors)"),
    "waymo": PublishedVehicleStats("Vehicle", (4.80, 2.10, 1.78), (1.16, 0.30, 0.41), (4.63, 2.08, 1.69), 30.2,
                                   "3DTrans, Waymo Vehicle (every vehicle; mirrors included)"),
}

#: Relative tolerances of :func:`compare_with_published`: means and medians within 5 %,
#: standard deviations within 25 %, objects per frame within 20 %.
TOLERANCE = {"mean": 0.05, "median": 0.05, "std": 0.25, "per_frame": 0.20}
#: Boxes are grown by this much (m) when counting their points: simulated labels are the tight
#: box of the shape, so range noise (2 cm) puts about half of the near-face returns just outside it.
BOX_POINT_MARGIN = 0.05


@dataclass
class DatasetStats:
    frames: int
    points_per_frame: Dict[str, float]
    label_counts: Dict[str, int]
    labels_per_frame: Dict[str, float]
    domain: Optional[str]
    vehicle_class: str
    vehicle_size_mean: Optional[List[float]]
    vehicle_size_std: Optional[List[float]]
    vehicle_size_percentiles: Dict[str, List[float]]
    occlusion_histogram: List[int]
    vehicle_points_by_distance: List[Dict[str, float]] = field(default_factory=list)
    published_comparison: List[Dict[str, object]] = field(default_factory=list)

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


def domain_facts(root: Path) -> Tuple[Optional[str], np.ndarray]:
    """The domain name and sensor BEV position from ``domain.json`` (``None`` and the origin without one)."""
    dj = root / "domain.json"
    if not dj.exists():
        return None, np.zeros(2)
    try:
        obj = json.loads(dj.read_text())
    except ValueError:
        return None, np.zeros(2)
    try:
        sensor_xy = np.asarray(obj["sensor"]["position_in_points_frame"][:2], float)
    except (KeyError, TypeError, ValueError):
        sensor_xy = np.zeros(2)
    name = obj.get("name") if isinstance(obj, dict) else None
    return (name if isinstance(name, str) else None), sensor_xy


def dataset_stats(root: Path, max_frames: Optional[int] = None, vehicle_class: Optional[str] = None) -> DatasetStats:
    """Statistics of the dataset at ``root`` (see the module doc).

    ``vehicle_class`` defaults to the published vehicle class of the domain named in
    ``domain.json`` (``Car`` for an unknown or absent domain).
    """
    root = Path(root)
    ids = frame_ids(root)
    if max_frames is not None:
        ids = ids[:max_frames]
    if not ids:
        raise InputError("the dataset has no frames", root)
    domain, sensor_xy = domain_facts(root)
    published = PUBLISHED_VEHICLE_STATS.get(domain or "")
    if vehicle_class is None:
        vehicle_class = published.label if published else "Car"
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
        cars = objs.select(objs.name == vehicle_class)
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
    stats = DatasetStats(
        frames=len(ids),
        points_per_frame={"mean": float(n.mean()), "median": float(np.median(n)), "min": float(n.min()), "max": float(n.max())},
        label_counts=dict(sorted(counts.items())),
        labels_per_frame={k: v / len(ids) for k, v in sorted(counts.items())},
        domain=domain,
        vehicle_class=vehicle_class,
        vehicle_size_mean=size_arr.mean(0).round(4).tolist() if len(size_arr) else None,
        vehicle_size_std=size_arr.std(0).round(4).tolist() if len(size_arr) else None,
        vehicle_size_percentiles={f"p{q}": np.percentile(size_arr, q, axis=0).round(4).tolist()
                                  for q in PERCENTILES} if len(size_arr) else {},
        occlusion_histogram=occl.tolist(),
        vehicle_points_by_distance=by_dist,
    )
    if published is not None and vehicle_class == published.label:
        stats.published_comparison = compare_with_published(stats, published)
    return stats


def compare_with_published(stats: DatasetStats, published: PublishedVehicleStats) -> List[Dict[str, object]]:
    """One row per checked figure: ``{"figure", "simulated", "published", "relative_error", "ok"}``.

    Figures: mean and std of l, w, h, their medians where published, and vehicles per frame.
    A missing simulated figure (no vehicle labelled) is a failed row.
    """
    rows: List[Dict[str, object]] = []

    def add(figure: str, kind: str, sim: Optional[float], pub: float) -> None:
        err = None if sim is None else abs(sim - pub) / pub
        rows.append({"figure": figure, "simulated": sim, "published": pub,
                     "relative_error": None if err is None else round(err, 4),
                     "ok": err is not None and err <= TOLERANCE[kind]})

    sim_median = stats.vehicle_size_percentiles.get("p50")
    for i, dim in enumerate("lwh"):
        add(f"{dim} mean", "mean", stats.vehicle_size_mean[i] if stats.vehicle_size_mean else None,
            published.mean[i])
        add(f"{dim} std", "std", stats.vehicle_size_std[i] if stats.vehicle_size_std else None, published.std[i])
        if published.median is not None:
            add(f"{dim} median", "median", sim_median[i] if sim_median else None, published.median[i])
    add("per frame", "per_frame", stats.labels_per_frame.get(published.label), published.per_frame)
    return rows


def format_stats(s: DatasetStats) -> str:
    p = s.points_per_frame
    lines = [f"frames: {s.frames}",
             f"points/frame: mean {p['mean']:.0f}  median {p['median']:.0f}  min {p['min']:.0f}  max {p['max']:.0f}",
             "labels:  " + "  ".join(f"{k} {v} ({s.labels_per_frame[k]:.2f}/frame)" for k, v in s.label_counts.items())]
    if s.vehicle_size_mean is not None:
        fmt = lambda v: "/".join(f"{x:.2f}" for x in v)
        lines.append(f"{s.vehicle_class} size l/w/h: mean {fmt(s.vehicle_size_mean)}  std {fmt(s.vehicle_size_std)}  "
                     + "  ".join(f"{k} {fmt(v)}" for k, v in s.vehicle_size_percentiles.items()))
    if s.published_comparison:
        pub = PUBLISHED_VEHICLE_STATS[s.domain or ""]
        lines.append(f"against the published {s.domain} figures ({pub.source}):")
        lines.append(f"  {'figure':<10} {'simulated':>10} {'published':>10} {'error':>7}  within tolerance")
        for row in s.published_comparison:
            sim = "-" if row["simulated"] is None else f"{row['simulated']:.2f}"
            err = "-" if row["relative_error"] is None else f"{100 * row['relative_error']:.1f}%"
            lines.append(f"  {row['figure']:<10} {sim:>10} {row['published']:>10.2f} {err:>7}  "
                         f"{'yes' if row['ok'] else 'NO (outside tolerance)'}")
        bad = sum(not row["ok"] for row in s.published_comparison)
        lines.append(f"  {len(s.published_comparison) - bad} of {len(s.published_comparison)} within tolerance "
                     f"(means/medians 5 %, std 25 %, per frame 20 %)")
    lines.append("occlusion 0/1/2/3: " + "/".join(str(v) for v in s.occlusion_histogram))
    if s.vehicle_points_by_distance:
        lines.append(f"{'distance (m)':>14} {'cars':>6} {'median pts':>11} {'mean pts':>9} {'0-point':>8}")
        for row in s.vehicle_points_by_distance:
            hi = "inf" if not np.isfinite(row["to"]) else f"{row['to']:.0f}"
            lines.append(f"{row['from']:>8.0f}-{hi:<5} {row['cars']:>6} {row['median_points']:>11.0f} "
                         f"{row['mean_points']:>9.1f} {row['zero_point_share']:>8.2f}")
    return "\n".join(lines)
