"""Realism metrics of LiDAR frames, the same for real and simulated data (used by
``benchmarks/sim_realism.py`` and ``tests/test_sim_realism.py``).

Per frame (points in the LiDAR frame, boxes ``(M, 7)`` in the same frame):

- ``points``: number of points;
- ``z_percentiles``: z at the 5th/25th/50th/75th/95th percentiles;
- ``ground_height``: the mode (2 cm bins) of z over points 5-20 m ahead within
  |y| < 6 m and outside every labelled box, i.e. the road surface in front;
- ``intensity_mean``;
- per car (``Car`` label): horizontal distance from the sensor, points inside the box
  (grown by ``stats.BOX_POINT_MARGIN``, as ``sim stats`` counts), its occlusion level, and the share of them on the box's half nearer to the sensor (split
  by the plane through the box centre perpendicular to the sensor-to-centre
  direction). A surface scanner sees the near half: the share is close to 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from cornerpoint3d.geometry.boxes import points_in_boxes
from cornerpoint3d.sim.realism_frames import LabelledFrame, read_kitti_frame, simulated_frame
from cornerpoint3d.sim.stats import BOX_POINT_MARGIN

Z_PERCENTILES = (5, 25, 50, 75, 95)


@dataclass
class CarObservation:
    distance: float
    points: int
    near_half_share: float
    occluded: int = 0


@dataclass
class FrameMetrics:
    points: int
    z_percentiles: List[float]
    ground_height: float
    intensity_mean: float
    cars: List[CarObservation] = field(default_factory=list)


def ground_height(points: np.ndarray, boxes: np.ndarray) -> float:
    p = points[(points[:, 0] > 5) & (points[:, 0] < 20) & (np.abs(points[:, 1]) < 6)]
    if len(boxes):
        p = p[~points_in_boxes(p, boxes, margin=0.3).any(axis=1)]
    if len(p) == 0:
        return float("nan")
    hist, edges = np.histogram(p[:, 2], bins=np.arange(-4.0, 3.0, 0.02))
    k = int(hist.argmax())
    return float((edges[k] + edges[k + 1]) / 2)


def frame_metrics(points: np.ndarray, boxes: np.ndarray, names: Sequence[str],
                  sensor_xy: Sequence[float] = (0.0, 0.0), occluded: Optional[Sequence[int]] = None) -> FrameMetrics:
    """Metrics of one frame (see the module docstring); ``occluded`` are the KITTI levels of the boxes."""
    pts = np.asarray(points, dtype=np.float64)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 7)
    names = np.asarray(names, dtype=object)
    occl = np.zeros(len(boxes), dtype=np.int64) if occluded is None else np.asarray(occluded, dtype=np.int64)
    cars = []
    sx, sy = float(sensor_xy[0]), float(sensor_xy[1])
    for b, level in zip(boxes[names == "Car"], occl[names == "Car"]):
        r = 0.5 * np.hypot(b[3], b[4]) + 0.1
        crop = pts[(np.abs(pts[:, 0] - b[0]) <= r) & (np.abs(pts[:, 1] - b[1]) <= r)]
        inside = crop[points_in_boxes(crop, b[None], margin=BOX_POINT_MARGIN)[:, 0]]
        centre = np.array([b[0] - sx, b[1] - sy])
        dist = float(np.linalg.norm(centre))
        share = float("nan")
        if len(inside):
            toward = centre / max(dist, 1e-9)
            share = float(np.mean((inside[:, :2] - b[:2]) @ toward < 0))
        cars.append(CarObservation(dist, int(len(inside)), share, int(level)))
    return FrameMetrics(
        points=int(len(pts)),
        z_percentiles=[float(v) for v in np.percentile(pts[:, 2], Z_PERCENTILES)],
        ground_height=ground_height(pts, boxes),
        intensity_mean=float(pts[:, 3].mean()),
        cars=cars,
    )


def labelled_frame_metrics(frame: LabelledFrame) -> FrameMetrics:
    """Metrics of one :class:`~cornerpoint3d.sim.realism_frames.LabelledFrame`."""
    return frame_metrics(frame.points, frame.boxes, frame.names, frame.sensor_xy, frame.occluded)


def kitti_frame_metrics(root: Path, frame_id: str) -> FrameMetrics:
    """Metrics of one frame of a dataset in the KITTI layout (``root/training/...``)."""
    return labelled_frame_metrics(read_kitti_frame(root, frame_id))


def simulated_frame_metrics(cfg, seed: int, index: int) -> FrameMetrics:
    """Metrics of simulated frame ``index`` with its *labelled* cars (as written to label_2)."""
    return labelled_frame_metrics(simulated_frame(cfg, seed, index))


@dataclass
class Summary:
    frames: int
    points_mean: float
    z_percentiles: List[float]
    ground_height: float
    intensity_mean: float
    car_distance: np.ndarray
    car_points: np.ndarray
    car_occluded: np.ndarray
    near_half_share: float  # over cars with >= 10 points: near-half points / all points

    def points_fit(self) -> np.ndarray:
        """Least-squares ``(a, b)`` of ``log(points) = a - b log(distance)`` over unoccluded
        (level 0) cars with points."""
        m = (self.car_points > 0) & (self.car_occluded == 0)
        x, y = np.log(self.car_distance[m]), np.log(self.car_points[m])
        b, a = np.polyfit(x, y, 1)
        return np.array([a, -b])


def summarize(frames: Sequence[FrameMetrics]) -> Summary:
    cars = [c for f in frames for c in f.cars]
    many = [c for c in cars if c.points >= 10]
    near = sum(c.near_half_share * c.points for c in many)
    total = sum(c.points for c in many)
    return Summary(
        frames=len(frames),
        points_mean=float(np.mean([f.points for f in frames])),
        z_percentiles=np.mean([f.z_percentiles for f in frames], axis=0).tolist(),
        ground_height=float(np.nanmean([f.ground_height for f in frames])),
        intensity_mean=float(np.mean([f.intensity_mean for f in frames])),
        car_distance=np.array([c.distance for c in cars]),
        car_points=np.array([c.points for c in cars]),
        car_occluded=np.array([c.occluded for c in cars], dtype=np.int64),
        near_half_share=float(near / total) if total else float("nan"),
    )


@dataclass
class Check:
    name: str
    real: str
    sim: str
    band: str
    ok: bool
    gap: float = float("nan")  # |sim - real| where the band is real +- tolerance
    tolerance: float = float("nan")


def compare(real_frames: Sequence[FrameMetrics], sim_frames: Sequence[FrameMetrics]) -> List[Check]:
    """Tolerance checks of a simulated domain against real frames (bands derived from the real ones).

    - points/frame: sim mean within +-25 % of the real mean;
    - z percentiles (5th, 50th, 95th): sim mean within the range of the real frames widened by 0.3 m
      (the 50th also depends on the scene: its band is widened by 0.5 m);
    - ground height: within 0.1 m of the real mean;
    - car points against distance: each unoccluded real car's count within a factor 2.5 of the sim
      power-law fit over unoccluded cars at its distance (a car's count varies about that much with
      its heading and size);
    - near-half share: sim >= 0.85 and >= (the real share - 0.1).
    """
    real, sim = summarize(real_frames), summarize(sim_frames)
    checks = []
    lo, hi = 0.75 * real.points_mean, 1.25 * real.points_mean
    checks.append(Check("points/frame", f"{real.points_mean:.0f}", f"{sim.points_mean:.0f}",
                        f"[{lo:.0f}, {hi:.0f}]", lo <= sim.points_mean <= hi))
    zs = np.array([f.z_percentiles for f in real_frames])
    for k, pct in enumerate(Z_PERCENTILES):
        if pct not in (5, 50, 95):
            continue
        widen = 0.5 if pct == 50 else 0.3
        lo, hi = zs[:, k].min() - widen, zs[:, k].max() + widen
        v = sim.z_percentiles[k]
        checks.append(Check(f"z p{pct} (m)", f"{real.z_percentiles[k]:.2f}", f"{v:.2f}", f"[{lo:.2f}, {hi:.2f}]",
                            bool(lo <= v <= hi)))
    g_lo, g_hi = real.ground_height - 0.1, real.ground_height + 0.1
    checks.append(Check("ground height (m)", f"{real.ground_height:.2f}", f"{sim.ground_height:.2f}",
                        f"[{g_lo:.2f}, {g_hi:.2f}]", bool(g_lo <= sim.ground_height <= g_hi)))
    a, b = sim.points_fit()
    for d, n, level in zip(real.car_distance, real.car_points, real.car_occluded):
        if level != 0:
            continue
        pred = float(np.exp(a - b * np.log(d)))
        checks.append(Check(f"car points at {d:.0f} m", f"{n}", f"{pred:.0f} (fit)",
                            f"[{pred / 2.5:.0f}, {pred * 2.5:.0f}]", bool(pred / 2.5 <= n <= pred * 2.5)))
    checks.append(Check("near-half share of car points", f"{real.near_half_share:.3f}", f"{sim.near_half_share:.3f}",
                        f">= {max(0.85, real.near_half_share - 0.1):.3f}",
                        bool(sim.near_half_share >= max(0.85, real.near_half_share - 0.1))))
    return checks


def format_checks(checks: Sequence[Check]) -> str:
    rows = [f"{'metric':<32} {'real':>10} {'sim':>14} {'band':>20}  ok"]
    rows += [f"{c.name:<32} {c.real:>10} {c.sim:>14} {c.band:>20}  {'yes' if c.ok else 'NO'}" for c in checks]
    return "\n".join(rows)


def metrics_dict(checks: Sequence[Check]) -> Dict[str, bool]:
    return {c.name: c.ok for c in checks}
