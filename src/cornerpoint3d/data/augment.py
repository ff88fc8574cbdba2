"""Global (whole-scene) augmentations: random flip, world rotation, world scaling.

Each is a frozen dataclass ``__call__(sample, rng) -> sample`` drawing only from
the ``numpy.random.Generator`` it is given, so a seeded generator reproduces a
pipeline exactly. They act on points (xyz; features untouched) and boxes in
the current LiDAR frame (z-shifted when run after the integration step), about
the frame origin, as the ST3D/OpenPCDet world augmentations do.

Box updates (``(x, y, z, l, w, h, yaw)``):
- flip across the x axis (y -> -y): ``yaw -> -yaw``;
- flip across the y axis (x -> -x): ``yaw -> pi - yaw``;
- rotation by ``a`` about +z: centre rotated, ``yaw -> yaw + a``;
- scaling by ``s``: centre and sizes times ``s``.
Yaws are wrapped to ``[-pi, pi)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numba
import numpy as np

from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.data.transforms import record
from cornerpoint3d.geometry.boxes import wrap_angle


def _boxes(sample: FrameSample) -> np.ndarray:
    return np.array(sample.gt_boxes, dtype=np.float64, copy=True).reshape(-1, 7)


def flip_frame(sample: FrameSample, axis: str) -> FrameSample:
    """Mirror the frame: ``axis="x"`` negates y (flip across the x axis), ``"y"`` negates x."""
    points, boxes = sample.points.copy(), _boxes(sample)
    col = 1 if axis == "x" else 0
    points[:, col] = -points[:, col]
    boxes[:, col] = -boxes[:, col]
    boxes[:, 6] = wrap_angle(-boxes[:, 6] if axis == "x" else np.pi - boxes[:, 6])
    return record(sample, f"flip_{axis}", points=points, gt_boxes=boxes)


@numba.njit(cache=True)
def _rotated_points(points: np.ndarray, c: float, s: float) -> np.ndarray:
    """A copy of ``points`` with x, y rotated: computed in float64, stored in the points' dtype
    (one pass; the same numbers as numpy's float64 expression assigned into the array)."""
    out = points.copy()
    for i in range(points.shape[0]):
        x, y = np.float64(points[i, 0]), np.float64(points[i, 1])
        out[i, 0] = x * c - y * s
        out[i, 1] = x * s + y * c
    return out


@numba.njit(cache=True)
def _scaled_points(points: np.ndarray, factor) -> np.ndarray:
    """A copy of ``points`` with xyz multiplied by ``factor`` (of the points' dtype), in one pass."""
    out = points.copy()
    for i in range(points.shape[0]):
        for k in range(3):
            out[i, k] = points[i, k] * factor
    return out


def rotate_frame(sample: FrameSample, angle: float) -> FrameSample:
    """Rotate points and boxes by ``angle`` radians counter-clockwise about +z."""
    boxes = _boxes(sample)
    c, s = np.cos(angle), np.sin(angle)
    points = _rotated_points(np.ascontiguousarray(sample.points), float(c), float(s))
    bx, by = boxes[:, 0].copy(), boxes[:, 1].copy()
    boxes[:, 0], boxes[:, 1] = bx * c - by * s, bx * s + by * c
    boxes[:, 6] = wrap_angle(boxes[:, 6] + angle)
    return record(sample, f"rotate({angle:.4f})", points=points, gt_boxes=boxes)


def scale_frame(sample: FrameSample, factor: float) -> FrameSample:
    """Scale point xyz and box centres and sizes by ``factor`` about the origin."""
    boxes = _boxes(sample)
    points = np.ascontiguousarray(sample.points)
    points = _scaled_points(points, points.dtype.type(np.float32(factor)))
    boxes[:, :6] *= factor
    return record(sample, f"scale({factor:.4f})", points=points, gt_boxes=boxes)


@dataclass(frozen=True)
class RandomFlip:
    """Flip across the x axis and/or the y axis, each with probability ``probability``."""

    along_x: bool = True
    along_y: bool = True
    probability: float = 0.5

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        # Draw both coins every time so the random stream does not depend on the outcome.
        coins = rng.random(2) < self.probability
        if self.along_x and coins[0]:
            sample = flip_frame(sample, "x")
        if self.along_y and coins[1]:
            sample = flip_frame(sample, "y")
        return sample


@dataclass(frozen=True)
class RandomRotation:
    """World rotation by an angle ~ U(low, high) radians (ST3D: +-pi/4; nuScenes +-0.3925)."""

    angle_range: Tuple[float, float] = (-np.pi / 4, np.pi / 4)

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        return rotate_frame(sample, float(rng.uniform(*self.angle_range)))


@dataclass(frozen=True)
class RandomScaling:
    """World scaling by a factor ~ U(low, high) (ST3D: [0.95, 1.05])."""

    scale_range: Tuple[float, float] = (0.95, 1.05)

    def __post_init__(self) -> None:
        if not 0 < self.scale_range[0] <= self.scale_range[1]:
            raise ValueError(f"scale_range must satisfy 0 < low <= high, got {self.scale_range}")

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        return scale_frame(sample, float(rng.uniform(*self.scale_range)))
