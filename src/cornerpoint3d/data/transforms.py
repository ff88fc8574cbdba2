"""Deterministic frame transforms ``FrameSample -> FrameSample`` (data integration steps).

Every transform is a small frozen dataclass with ``__call__(sample, rng)``; the
``rng`` argument (a ``numpy.random.Generator``) is what random augmentations use
(``data/augment.py``), deterministic ones ignore it, so a pipeline is just a
list. No transform mutates its input; each returns ``sample.with_(...)`` and
appends its name to ``meta[META_APPLIED]``.

Frames: all transforms work in the LiDAR (points) frame; after :class:`ShiftZ`
the frame is the z-shifted one (ground near z = 0), and ``meta[META_Z_SHIFT]``
records the total shift so that predictions can be shifted back and the camera
projection (:class:`FovFilter`) stays correct.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Literal, Protocol, Tuple

import numba
import numpy as np

from cornerpoint3d.data.sample import META_APPLIED, META_POINTS_FILE, META_Z_SHIFT, FrameSample
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.boxes import corners_3d, count_points_in_boxes
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE, KittiCalib


class Transform(Protocol):
    """A frame transform; random ones draw from ``rng`` only."""

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample: ...


def record(sample: FrameSample, name: str, **changes) -> FrameSample:
    """``sample.with_(**changes)`` with ``name`` appended to the applied-transform list."""
    meta = dict(sample.meta)
    meta[META_APPLIED] = list(meta.get(META_APPLIED, [])) + [name]
    return sample.with_(meta=meta, **changes)


def select_boxes(sample: FrameSample, keep: np.ndarray, name: str, **changes) -> FrameSample:
    """Keep the boxes (and names) where ``keep`` holds."""
    return record(sample, name, gt_boxes=sample.gt_boxes[keep], gt_names=sample.gt_names[keep], **changes)


def z_shift_of(sample: FrameSample) -> float:
    """Total ground z-shift already applied to ``sample`` (0 if none)."""
    return float(sample.meta.get(META_Z_SHIFT, 0.0))


@dataclass(frozen=True)
class ShiftZ:
    """Add ``z_shift`` to the z of points and boxes (ST3D's SHIFT_COOR), recorded in meta."""

    z_shift: float

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        points = sample.points.copy()
        points[:, 2] += np.float32(self.z_shift)
        boxes = np.array(sample.gt_boxes, dtype=np.float64, copy=True).reshape(-1, 7)
        boxes[:, 2] += self.z_shift
        out = record(sample, f"shift_z({self.z_shift:g})", points=points, gt_boxes=boxes)
        out.meta[META_Z_SHIFT] = z_shift_of(sample) + self.z_shift
        return out


@dataclass(frozen=True)
class EgoFilter:
    """Drop the points closer than ``radius`` metres (BEV) to the points-frame origin.

    These are the sensor vehicle's own returns (roof, mirrors, bonnet) and the
    blind zone around the sensor; boxes are left as they are.
    """

    radius: float

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        xy = sample.points[:, :2].astype(np.float64)
        keep = np.einsum("ij,ij->i", xy, xy) >= self.radius ** 2
        return record(sample, f"ego_filter({self.radius:g})", points=sample.points[keep])


@dataclass(frozen=True)
class MapClasses:
    """Rename classes through ``class_map``; names not in the map are left as they are."""

    class_map: Dict[str, str]

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        names = np.array([self.class_map.get(str(n), str(n)) for n in sample.gt_names], dtype=object)
        return record(sample, "map_classes", gt_names=names)


@dataclass(frozen=True)
class KeepClasses:
    """Drop the boxes whose (mapped) class is not one of ``class_names``."""

    class_names: Tuple[str, ...]

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        keep = np.isin(sample.gt_names.astype(str), list(self.class_names)) if len(sample.gt_names) else \
            np.zeros(0, dtype=bool)
        return select_boxes(sample, keep, "keep_classes")


def in_image_mask(calib: KittiCalib, xyz_lidar: np.ndarray, image_size: Tuple[int, int]) -> np.ndarray:
    """``(N,)`` bool: the LiDAR-frame points project into image_2 with depth >= 0."""
    uv, depth = calib.lidar_to_image(xyz_lidar)
    w, h = image_size
    with np.errstate(invalid="ignore"):
        return (depth >= 0) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)


@dataclass(frozen=True)
class FovFilter:
    """Keep points, and boxes whose centre, that project into image_2 (KITTI front view).

    The projection uses the frame's calib in its original LiDAR frame: any z-shift
    already applied is undone for the projection. Run it before flips/rotations.
    """

    image_size: Tuple[int, int] = KITTI_IMAGE_SIZE

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        if sample.calib is None:
            raise InputError("the front-view (FOV) filter needs a camera calib, and this frame has none",
                             sample.meta.get(META_POINTS_FILE, sample.frame_id))
        unshift = np.array([0.0, 0.0, z_shift_of(sample)])
        keep_points = in_image_mask(sample.calib, sample.points[:, :3] - unshift, self.image_size)
        boxes = np.asarray(sample.gt_boxes, dtype=np.float64).reshape(-1, 7)
        keep_boxes = in_image_mask(sample.calib, boxes[:, :3] - unshift, self.image_size)
        return select_boxes(sample, keep_boxes, "fov_filter", points=sample.points[keep_points])


@dataclass(frozen=True)
class RangeFilter:
    """Drop points outside ``point_range`` (half-open ``[min, max)`` per axis, as the voxel grid)
    and boxes outside it.

    ``box_rule``: ``"center"`` keeps a box whose centre lies in the closed range;
    ``"any_corner"`` keeps a box with at least one 3D corner in it.
    """

    point_range: Tuple[float, float, float, float, float, float]
    box_rule: Literal["center", "any_corner"] = "center"

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        lo = np.asarray(self.point_range[:3], dtype=np.float32)
        hi = np.asarray(self.point_range[3:], dtype=np.float32)
        xyz = sample.points[:, :3]
        keep_points = _in_range(xyz, lo, hi)
        boxes = np.asarray(sample.gt_boxes, dtype=np.float64).reshape(-1, 7)
        lo64, hi64 = np.asarray(self.point_range[:3], float), np.asarray(self.point_range[3:], float)
        if self.box_rule == "center":
            keep_boxes = np.all((boxes[:, :3] >= lo64) & (boxes[:, :3] <= hi64), axis=1)
        else:
            corners = corners_3d(boxes) if len(boxes) else np.zeros((0, 8, 3))
            keep_boxes = np.all((corners >= lo64) & (corners <= hi64), axis=2).any(axis=1)
        return select_boxes(sample, keep_boxes, "range_filter", points=sample.points[keep_points])


@numba.njit(cache=True)
def _in_range(xyz: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``lo <= xyz < hi`` on all three axes, per point (one pass; numpy's mask, without its temporaries)."""
    out = np.empty(xyz.shape[0], dtype=np.bool_)
    for i in range(xyz.shape[0]):
        out[i] = (lo[0] <= xyz[i, 0] < hi[0]) and (lo[1] <= xyz[i, 1] < hi[1]) and (lo[2] <= xyz[i, 2] < hi[2])
    return out


@dataclass(frozen=True)
class MinPointsInBox:
    """Drop boxes holding fewer than ``min_points`` points (nuScenes' FILTER_MIN_POINTS_IN_GT)."""

    min_points: int

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        counts = count_points_in_boxes(sample.points, sample.gt_boxes, at_most=self.min_points)
        return select_boxes(sample, counts >= self.min_points, f"min_points_in_box({self.min_points})")


@dataclass(frozen=True)
class SelectFeatures:
    """Keep the first ``num_features`` point columns (3 = xyz only, as the paper's models)."""

    num_features: int

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        if sample.points.shape[1] < self.num_features:
            raise InputError(f"the model wants {self.num_features} point features but the frame has "
                             f"{sample.points.shape[1]}", sample.meta.get(META_POINTS_FILE, sample.frame_id))
        return record(sample, f"select_features({self.num_features})",
                      points=np.ascontiguousarray(sample.points[:, : self.num_features]))


@dataclass(frozen=True)
class ShufflePoints:
    """Permute the points (training: which points survive the voxel caps then varies)."""

    def __call__(self, sample: FrameSample, rng: np.random.Generator) -> FrameSample:
        # take(): the same rows as fancy indexing, 3x faster for (P, F) float32 points
        return record(sample, "shuffle_points", points=sample.points.take(rng.permutation(len(sample.points)), axis=0))
