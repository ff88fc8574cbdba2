"""Object-size augmentations for domain shift: ROS and SN (ST3D).

Both resize ground-truth boxes *and the points inside them* in the box frame,
keeping each box's bottom on the ground:

- :class:`RandomObjectScaling` (ROS): each box gets one random factor ``s`` for
  ``l, w, h``. Up to ``num_candidates`` (50) factors ``~ U(low, high)`` are drawn;
  the first whose scaled box has zero BEV overlap with every other ground-truth
  box is used, else the box is left as it is. Points inside the box are scaled
  by ``s`` about the box centre in the box frame and the centre is raised by
  ``(s - 1) h / 2``; when ``s > 1``, other (background) points that the enlarged
  box now covers are removed.
- :class:`StatisticalNormalization` (SN): a fixed ``(dl, dw, dh)`` per class
  (target mean size minus source mean size) is added; points inside scale per
  axis by ``new / old`` size, the centre rises by ``dh / 2``; a box whose new size
  is not positive is dropped (its points stay, as background); when any of
  ``dl, dw, dh`` is positive, background points inside the new box are removed.

Boxes are processed in order; each works on the points as left by the previous
ones. Point order and features are preserved (removed points aside).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Mapping, Optional, Tuple

import numba
import numpy as np

from cornerpoint3d.data.bev_overlap import bev_overlap_matrix
from cornerpoint3d.data.domain import DomainInfo
from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.data.transforms import record
from cornerpoint3d.geometry.boxes import from_local, points_in_boxes, to_local

Size3 = Tuple[float, float, float]

#: Metres added to a box's reach before the cheap window test (float32 points, float64 boxes).
WINDOW_PAD = 0.05

#: ST3D's ROS ranges per task (source->target), car. (W->K: data config; the model config says 0.7-0.95.)
ST3D_ROS_RANGES: Dict[str, Tuple[float, float]] = {
    "waymo->kitti": (0.75, 0.95), "nuscenes->kitti": (0.75, 1.0), "waymo->nuscenes": (0.85, 1.05),
    "waymo->lyft": (0.7, 1.0), "kitti->kitti": (0.9, 1.1),
}

#: ST3D's SN size deltas (target mean - source mean, ``(dl, dw, dh)`` metres) per task and class.
ST3D_SN_DELTAS: Dict[str, Dict[str, Size3]] = {
    "waymo->kitti": {"Car": (-0.91, -0.49, -0.26), "Pedestrian": (-0.09, -0.23, 0.03),
                     "Cyclist": (-0.04, -0.27, -0.05)},
    "nuscenes->kitti": {"Car": (-0.75, -0.34, -0.20), "Pedestrian": (0.09, -0.06, 0.0),
                        "Cyclist": (-0.14, -0.12, 0.34)},
    "waymo->nuscenes": {"Car": (-0.16, -0.15, -0.06)},
    "waymo->lyft": {"Car": (-0.07, -0.20, -0.08)},
}


def _bev_reach(box: np.ndarray) -> float:
    """Half the BEV diagonal of ``box`` ``(7,)``: no point of its footprint is farther from its centre."""
    return float(np.hypot(box[3] / 2, box[4] / 2))


@numba.njit(cache=True)
def _window(points: np.ndarray, cx: float, cy: float, reach: float) -> np.ndarray:
    """Indices (ascending) of the points with ``|x - cx| <= reach`` and ``|y - cy| <= reach``."""
    found = np.empty(points.shape[0], dtype=np.int64)
    n = 0
    for i in range(points.shape[0]):
        if abs(points[i, 0] - cx) <= reach and abs(points[i, 1] - cy) <= reach:
            found[n] = i
            n += 1
    return found[:n].copy()


def _near(points: np.ndarray, centre: np.ndarray, reach: float) -> np.ndarray:
    """Indices of the points whose x and y lie within ``reach`` of ``centre`` (a square window):
    every point a box of that reach holds is among them (the exact test runs on these only)."""
    return _window(points, float(centre[0]), float(centre[1]), float(reach) + WINDOW_PAD)


def resize_object(points: np.ndarray, box: np.ndarray, factors: np.ndarray,
                  remove_covered_background: bool, in_place: bool = False) -> Tuple[np.ndarray, np.ndarray]:
    """Resize one box by per-axis ``factors`` ``(3,)`` (l, w, h) with its points, bottom kept.

    Args:
        points: ``(P, F)`` float32, the whole frame.
        box: ``(7,)`` the box.
        factors: ``(3,)`` new size / old size.
        remove_covered_background: drop points outside the old box that the new box covers.
        in_place: move the points in ``points`` itself (a frame's loop over its boxes copies once).

    Returns:
        The new points ``(P', F)`` (order kept) and the new box ``(7,)``.
    """
    new_box = box.astype(np.float64).copy()
    new_box[3:6] = box[3:6] * factors
    new_box[2] = box[2] + (new_box[5] - box[5]) / 2  # keep the bottom face where it was
    # Only points near the box can be in the old or the new box: the exact test runs on those
    # (the same per-point test as over the whole frame, at a fraction of the cost per box).
    near = _near(points, box, max(_bev_reach(box), _bev_reach(new_box)))
    inside = near[points_in_boxes(points[near], box[None])[:, 0]]
    out = points if in_place else points.copy()
    local = to_local(points[inside], box) * factors
    out[inside, :3] = from_local(local, new_box).astype(np.float32)
    if remove_covered_background:
        was_inside = np.zeros(len(points), dtype=bool)
        was_inside[inside] = True
        covered = near[points_in_boxes(out[near], new_box[None])[:, 0] & ~was_inside[near]]
        out = np.delete(out, covered, axis=0)
    return out, new_box


@dataclass(frozen=True)
class RandomObjectScaling:
    """ROS (see the module doc).

    Attributes:
        scale_range: ``(low, high)`` of the uniform factor.
        num_candidates: factors tried per box before giving up on it.
        classes: class names to scale (``None``: every box).
    """

    scale_range: Tuple[float, float] = (0.75, 0.95)
    num_candidates: int = 50
    classes: Optional[Tuple[str, ...]] = None

    def __post_init__(self) -> None:
        if not 0 < self.scale_range[0] <= self.scale_range[1]:
            raise ValueError(f"scale_range must satisfy 0 < low <= high, got {self.scale_range}")
        if self.num_candidates < 1:
            raise ValueError("num_candidates must be >= 1")

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        points = sample.points
        boxes = np.array(sample.gt_boxes, dtype=np.float64, copy=True).reshape(-1, 7)
        for i in range(len(boxes)):
            if self.classes is not None and str(sample.gt_names[i]) not in self.classes:
                continue
            factors = rng.uniform(self.scale_range[0], self.scale_range[1], self.num_candidates)
            candidates = np.repeat(boxes[i][None], self.num_candidates, axis=0)
            candidates[:, 3:6] *= factors[:, None]
            candidates[:, 2] += (factors - 1) * boxes[i, 5] / 2
            others = np.delete(boxes, i, axis=0)
            # only boxes whose footprint can reach the largest candidate's can overlap it
            reach = np.hypot(others[:, 3] / 2, others[:, 4] / 2) + _bev_reach(candidates[np.argmax(factors)])
            others = others[np.hypot(others[:, 0] - boxes[i, 0], others[:, 1] - boxes[i, 1]) <= reach + WINDOW_PAD]
            free = ~bev_overlap_matrix(candidates, others).any(axis=1)
            if not free.any():
                continue
            s = float(factors[np.argmax(free)])  # the first collision-free candidate
            points, boxes[i] = resize_object(points, boxes[i], np.full(3, s), remove_covered_background=s > 1,
                                             in_place=points is not sample.points)
        return record(sample, "random_object_scaling", points=points, gt_boxes=boxes)


@dataclass(frozen=True)
class StatisticalNormalization:
    """SN (see the module doc). ``size_delta``: class -> ``(dl, dw, dh)`` metres added."""

    size_delta: Mapping[str, Size3] = field(default_factory=dict)

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        points = sample.points
        boxes = np.array(sample.gt_boxes, dtype=np.float64, copy=True).reshape(-1, 7)
        keep = np.ones(len(boxes), dtype=bool)
        for i in range(len(boxes)):
            delta = self.size_delta.get(str(sample.gt_names[i]))
            if delta is None:
                continue
            delta = np.asarray(delta, dtype=np.float64)
            new_size = boxes[i, 3:6] + delta
            if np.any(new_size <= 0):
                keep[i] = False
                continue
            points, boxes[i] = resize_object(points, boxes[i], new_size / boxes[i, 3:6],
                                             remove_covered_background=bool(np.any(delta > 0)),
                                             in_place=points is not sample.points)
        return record(sample, "statistical_normalization", points=points, gt_boxes=boxes[keep],
                      gt_names=sample.gt_names[keep])


def size_delta_between(source: DomainInfo, target: DomainInfo) -> Dict[str, Size3]:
    """SN deltas ``target mean - source mean`` for the classes both domains' ``size_stats`` have."""
    common = sorted(set(source.size_stats) & set(target.size_stats))
    return {c: tuple(float(t - s) for t, s in zip(target.size_stats[c].mean, source.size_stats[c].mean))
            for c in common}  # type: ignore[misc]
