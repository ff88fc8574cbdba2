"""Point cloud -> voxels on the CPU: numpy indexing + one numba pass.

``voxelize`` groups the points of one frame into a regular grid and returns,
per non-empty voxel, its points (zero padded), how many there are, and the voxel
index ``(z, y, x)``: exactly what ``spconv`` takes (``SparseConvTensor`` wants
``(batch, z, y, x)`` int32 indices and a spatial shape ``(nz, ny, nx)``). The
mean over a voxel's points (mean VFE) is left to the model, which divides the
padded sum by ``num_points``.

Grid
----
``geometry.grid.grid_size`` per axis (x, y, z), ``round((max - min) / voxel_size)``. A point's
voxel is ``floor((p - min) / voxel_size)``, computed in float32 as spconv
does; points whose index falls outside ``[0, grid_size)`` on any axis are
dropped (a point exactly at ``max`` may still land in the last voxel through
float32 rounding, as in spconv; ``RangeFilter`` removes such points first).
Linear order is x fastest, then y, then z.

Caps (deterministic, the same rule as spconv's ``PointToVoxel``)
----------------------------------------------------------------
- Voxels are numbered in order of **first appearance**: the voxel of the
  earliest in-range point (in input order) is voxel 0, and so on.
- Only the first ``max_voxels`` voxels in that order are kept; points of later
  voxels are dropped.
- Inside a voxel, the **first** ``max_points_per_voxel`` points in input order
  are kept; later ones are dropped.

So shuffling the points changes which ones survive a cap; the training
pipeline may shuffle before voxelizing, evaluation should not.

Implementation: a numba kernel walks the points once in input order with an open-addressing hash table (linear
voxel index -> voxel number), which gives the first-appearance numbering and
the first-points rule directly, in O(P). The kernel is compiled on first use
and cached on disk (``cache=True``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Tuple

import numba
import numpy as np

from cornerpoint3d.geometry.grid import grid_size

__all__ = ["Voxels", "batch_coords", "grid_size", "spatial_shape", "voxelize"]


@dataclass
class Voxels:
    """The voxels of one frame.

    Attributes:
        voxels: ``(V, T, F)`` float32, the points of each voxel in input order, zero padded.
        coords: ``(V, 3)`` int32 voxel indices ``(z, y, x)``.
        num_points: ``(V,)`` int32, real points per voxel, in ``[1, T]``.
    """

    voxels: np.ndarray
    coords: np.ndarray
    num_points: np.ndarray

    def __len__(self) -> int:
        return len(self.coords)


def spatial_shape(point_range: Sequence[float], voxel_size: Sequence[float]) -> Tuple[int, int, int]:
    """The spconv spatial shape ``(nz, ny, nx)``."""
    nx, ny, nz = grid_size(point_range, voxel_size)
    return nz, ny, nx


@numba.njit(cache=True)
def _voxelize_kernel(points: np.ndarray, lo: np.ndarray, vs: np.ndarray, grid: np.ndarray,
                     max_points: int, max_voxels: int):
    """One pass in input order with an open-addressing hash table keyed by the linear voxel index.

    ``lo``/``vs`` are float32 ``(3,)`` (the index is computed in float32, as in spconv),
    ``grid`` int64 ``(nx, ny, nz)``. Returns voxels ``(V, T, F)``, coords ``(V, 3)``
    (z, y, x) and counts ``(V,)``.
    """
    n, n_feat = points.shape
    nx, ny, nz = grid[0], grid[1], grid[2]
    capacity = 1
    while capacity < 2 * max(min(n, max_voxels), 1):
        capacity *= 2
    mask = capacity - 1
    table_key = np.full(capacity, -1, dtype=np.int64)
    table_val = np.empty(capacity, dtype=np.int64)
    n_vox_max = min(n, max_voxels)
    voxels = np.zeros((n_vox_max, max_points, n_feat), dtype=np.float32)
    coords = np.empty((n_vox_max, 3), dtype=np.int32)
    counts = np.zeros(n_vox_max, dtype=np.int32)
    n_vox = 0
    for i in range(n):
        cx = np.int64(np.floor((points[i, 0] - lo[0]) / vs[0]))
        cy = np.int64(np.floor((points[i, 1] - lo[1]) / vs[1]))
        cz = np.int64(np.floor((points[i, 2] - lo[2]) / vs[2]))
        if cx < 0 or cx >= nx or cy < 0 or cy >= ny or cz < 0 or cz >= nz:
            continue
        key = (cz * ny + cy) * nx + cx
        h = (key * 0x9E3779B97F4A7C15) & mask  # multiplicative hashing; int64 wrap-around is fine
        vid = -1
        while table_key[h] != -1:
            if table_key[h] == key:
                vid = table_val[h]
                break
            h = (h + 1) & mask
        if vid == -1:
            if n_vox == max_voxels:
                continue  # a new voxel beyond the cap: drop the point
            vid = n_vox
            n_vox += 1
            table_key[h] = key
            table_val[h] = vid
            coords[vid, 0] = cz
            coords[vid, 1] = cy
            coords[vid, 2] = cx
        c = counts[vid]
        if c < max_points:
            for f in range(n_feat):
                voxels[vid, c, f] = points[i, f]
            counts[vid] = c + 1
    return voxels[:n_vox], coords[:n_vox], counts[:n_vox]


def voxelize(points: np.ndarray, voxel_size: Sequence[float], point_range: Sequence[float],
             max_points_per_voxel: int, max_voxels: int) -> Voxels:
    """Group ``points`` ``(P, F)`` into voxels (see the module doc for the caps and order).

    Args:
        points: ``(P, F)`` float32, xyz first, in the frame ``point_range`` is given in.
        voxel_size: ``(3,)`` metres ``(dx, dy, dz)``.
        point_range: ``(6,)`` ``[xmin, ymin, zmin, xmax, ymax, zmax]``.
        max_points_per_voxel: ``T``, points kept per voxel (>= 1).
        max_voxels: voxels kept per frame (>= 1).

    Returns:
        :class:`Voxels` with ``V <= max_voxels`` voxels.
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ValueError(f"points must be (P, F>=3), got {pts.shape}")
    if max_points_per_voxel < 1 or max_voxels < 1:
        raise ValueError("max_points_per_voxel and max_voxels must be >= 1")
    pts = np.ascontiguousarray(pts, dtype=np.float32)
    grid = np.array(grid_size(point_range, voxel_size), dtype=np.int64)
    lo = np.asarray(point_range[:3], dtype=np.float32)
    vs = np.asarray(voxel_size, dtype=np.float32)
    voxels, coords, counts = _voxelize_kernel(pts, lo, vs, grid, int(max_points_per_voxel), int(max_voxels))
    return Voxels(voxels=np.ascontiguousarray(voxels), coords=np.ascontiguousarray(coords), num_points=counts)


def batch_coords(frames: Sequence[Voxels]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Concatenate per-frame voxels into one batch.

    Returns:
        ``voxels`` ``(sum V, T, F)``, ``num_points`` ``(sum V,)`` and ``coords`` ``(sum V, 4)``
        int32 ``(batch_index, z, y, x)``, the layout of :class:`~cornerpoint3d.models.batch.VoxelBatch`.
    """
    if not frames:
        raise ValueError("need at least one frame")
    coords = [np.column_stack([np.full(len(f), b, dtype=np.int32), f.coords]) for b, f in enumerate(frames)]
    return (np.concatenate([f.voxels for f in frames]), np.concatenate([f.num_points for f in frames]),
            np.concatenate(coords).astype(np.int32))
