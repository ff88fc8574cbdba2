"""The local ground and the above-ground clusters of a LiDAR frame outside the labelled boxes:
walls, fences, hedges, trees, poles, unlabelled objects. The same for real and simulated frames
(used by :mod:`cornerpoint3d.sim.realism_gap`); numpy only.

- **Region** (:func:`in_region`): points within :data:`REGION_RANGE` of the sensor (BEV) and
  within :data:`REGION_HALF_FOV_DEG` of straight ahead, i.e. inside KITTI's camera view, where
  objects are labelled (behind the car nothing is, so a cluster there may be a car).
- **Local ground** (:func:`local_ground`): the 5th-percentile z of the points in each 2 m x 2 m
  BEV cell, then the second lowest of those over the 3 x 3 cells around (the lowest where only
  one of them holds points); a point's height above the ground is its z minus that value.
  Slopes, kerbs and a road that rises ahead follow it; a wall or tree with no ground return
  within 3 m of it gets the ground of its own lowest points. The second lowest, not the lowest:
  real scans hold returns below the road (multipath off wet or glossy surfaces, a ditch), and
  one such cell would otherwise lower the ground of its eight neighbours by up to a metre
  (measured on the real KITTI fixtures: cluster heights 2.79 m with the lowest, 1.96 m with the
  second lowest; simulated frames, which have no such returns, 2.09 / 2.08 m).
- **Clusters** (:func:`above_ground_clusters`): points in the region more than
  :data:`MIN_HEIGHT` above the ground and outside every labelled box grown by
  :data:`BOX_MARGIN`, binned in 0.5 m BEV cells; the 8-connected components of occupied cells
  with at least :data:`MIN_CLUSTER_POINTS` points are the clusters. Per cluster: its points, its
  BEV length (the spread of its points along their principal horizontal axis), its height (the
  95th percentile of the points' height above the ground) and its **scattering**: the median
  over its 1 m voxels holding at least 8 of its points of ``lambda_3 / lambda_1`` (smallest over
  largest eigenvalue of the voxel points' 3-D covariance). A wall, a car side or a box face gives
  about 0 (points on a plane); returns scattered through foliage give 0.1 and more (a uniform
  ball: 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Sequence

import numpy as np

from cornerpoint3d.geometry.boxes import points_in_boxes

REGION_RANGE = 40.0
REGION_HALF_FOV_DEG = 40.0
GROUND_CELL = 2.0
GROUND_PERCENTILE = 5.0
MIN_HEIGHT = 0.3
BOX_MARGIN = 0.3
CLUSTER_CELL = 0.5
MIN_CLUSTER_POINTS = 10
VOXEL = 1.0
MIN_VOXEL_POINTS = 8


@dataclass
class Cluster:
    points: int
    length: float
    height: float
    scattering: float  # nan when no voxel holds enough points


def in_region(points: np.ndarray, sensor_xy: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """Mask ``(N,)`` of the points inside the labelled region (see the module doc)."""
    dx, dy = points[:, 0] - sensor_xy[0], points[:, 1] - sensor_xy[1]
    ahead = (dx > 0) & (np.abs(np.arctan2(dy, dx)) <= np.radians(REGION_HALF_FOV_DEG))
    return ahead & (np.hypot(dx, dy) <= REGION_RANGE)


def _cells(xy: np.ndarray, size: float):
    """Integer BEV cells of ``xy`` (shifted to start at 0) and the grid's shape."""
    ij = np.floor(xy / size).astype(np.int64)
    ij -= ij.min(axis=0)
    return ij, tuple(int(v) for v in ij.max(axis=0) + 1)


def local_ground(points: np.ndarray) -> np.ndarray:
    """The ground height ``(N,)`` under each point (see the module doc)."""
    if len(points) == 0:
        return np.zeros(0)
    ij, shape = _cells(points[:, :2], GROUND_CELL)
    cell = ij[:, 0] * shape[1] + ij[:, 1]
    order = np.lexsort((points[:, 2], cell))
    sorted_cells = cell[order]
    starts = np.flatnonzero(np.r_[True, sorted_cells[1:] != sorted_cells[:-1]])
    counts = np.diff(np.r_[starts, len(order)])
    pick = order[starts + np.floor(GROUND_PERCENTILE / 100 * (counts - 1)).astype(np.int64)]
    grid = np.full(shape[0] * shape[1], np.inf)
    grid[sorted_cells[starts]] = points[pick, 2]
    grid = np.pad(grid.reshape(shape), 1, constant_values=np.inf)
    around = np.sort([grid[1 + di:1 + di + shape[0], 1 + dj:1 + dj + shape[1]]
                      for di in (-1, 0, 1) for dj in (-1, 0, 1)], axis=0)
    low = np.where(np.isfinite(around[1]), around[1], around[0])  # second lowest, else the only one
    return low.reshape(-1)[cell]


def connected_cells(ij: np.ndarray) -> np.ndarray:
    """Component label ``(K,)`` of each occupied cell ``ij`` ``(K, 2)`` (distinct rows), 8-connected."""
    if len(ij) == 0:
        return np.zeros(0, dtype=np.int64)
    ij = ij - ij.min(axis=0) + 1
    shape = tuple(int(v) for v in ij.max(axis=0) + 2)
    flat = ij[:, 0] * shape[1] + ij[:, 1]
    label = np.full(shape[0] * shape[1], -1, dtype=np.int64)
    label[flat] = flat
    offsets = [di * shape[1] + dj for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    while True:
        cur = label[flat]
        nbr = np.stack([label[flat + o] for o in offsets])
        nbr[nbr < 0] = np.iinfo(np.int64).max
        new = np.minimum(cur, nbr.min(axis=0))
        new = np.minimum(new, label[new])  # pointer jumping: follow the smaller label's own label
        if np.array_equal(new, cur):
            break
        label[flat] = new
    return np.unique(label[flat], return_inverse=True)[1]


def _scattering(xyz: np.ndarray, group: np.ndarray, groups: int) -> np.ndarray:
    """``lambda_3 / lambda_1`` of each group's points (nan below :data:`MIN_VOXEL_POINTS`)."""
    n = np.bincount(group, minlength=groups).astype(np.float64)
    mean = np.stack([np.bincount(group, xyz[:, k], groups) for k in range(3)], 1) / np.maximum(n, 1)[:, None]
    d = xyz - mean[group]
    cov = np.zeros((groups, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = np.bincount(group, d[:, a] * d[:, b], groups) / np.maximum(n, 1)
    ev = np.linalg.eigvalsh(cov)
    out = ev[:, 0] / np.maximum(ev[:, 2], 1e-12)
    out[n < MIN_VOXEL_POINTS] = np.nan
    return out


def cluster_stats(xyz: np.ndarray, height: np.ndarray, label: np.ndarray) -> List[Cluster]:
    """The :class:`Cluster` of each label of points ``xyz`` with their heights above the ground."""
    out = []
    for k in range(int(label.max()) + 1 if len(label) else 0):
        m = label == k
        if m.sum() < MIN_CLUSTER_POINTS:
            continue
        p, hk = xyz[m], height[m]
        xy = p[:, :2] - p[:, :2].mean(axis=0)
        axis = np.linalg.eigh(xy.T @ xy)[1][:, -1]
        along = xy @ axis
        out.append(Cluster(int(m.sum()), float(along.max() - along.min()), float(np.percentile(hk, 95)),
                           voxel_scattering(p)))
    return out


def voxel_scattering(xyz: np.ndarray) -> float:
    """The median over the 1 m voxels holding at least :data:`MIN_VOXEL_POINTS` of the points
    ``xyz`` ``(N, 3)`` of ``lambda_3 / lambda_1`` (nan when no voxel holds that many)."""
    if len(xyz) < MIN_VOXEL_POINTS:
        return float("nan")
    _, group = np.unique(np.floor(xyz / VOXEL).astype(np.int64), axis=0, return_inverse=True)
    group = group.reshape(-1)
    sc = _scattering(xyz, group, int(group.max()) + 1)
    sc = sc[~np.isnan(sc)]
    return float(np.median(sc)) if len(sc) else float("nan")


def above_ground_clusters(points: np.ndarray, height: np.ndarray, boxes: np.ndarray,
                          sensor_xy: Sequence[float] = (0.0, 0.0)) -> List[Cluster]:
    """Clusters of the region's above-ground points outside every labelled box (module doc);
    ``height`` ``(N,)`` is each point's height above the local ground."""
    keep = in_region(points, sensor_xy) & (height > MIN_HEIGHT)
    if len(boxes):
        idx = np.flatnonzero(keep)
        keep[idx[points_in_boxes(points[idx, :3], boxes, margin=BOX_MARGIN).any(axis=1)]] = False
    p, h = points[keep, :3].astype(np.float64), height[keep]
    if len(p) == 0:
        return []
    ij = np.floor(p[:, :2] / CLUSTER_CELL).astype(np.int64)
    cells, cell_of_point = np.unique(ij, axis=0, return_inverse=True)
    label = connected_cells(cells)[cell_of_point.reshape(-1)]
    return cluster_stats(p, h, label)
