"""The voxel grid's size: voxels per axis of a point range cut by a voxel size.

``grid_size = round((max - min) / voxel_size)`` per axis ``(x, y, z)``, in float64, as
OpenPCDet's ``DataProcessor.transform_points_to_voxels`` (its ``np.round``). The detector's
config (``models.config.GridConfig``) and the voxelizer (``data.voxelize``) both take it from here.

A grid is refused when its dense size ``nx * ny * nz`` exceeds :data:`MAX_DENSE_VOXELS`: the
sparse backbone's spatial shape, the BEV maps and the voxelizer's linear index all scale with
it, and a grid that large is a mistake of units (``voxel_size: [1e-6, 1e-6, 1e-6]``: millimetres
written as metres) that would otherwise surface as an allocation of many gigabytes.
"""

from __future__ import annotations

import math
from typing import Sequence, Tuple

#: Most voxels a dense grid may have: 2**30 (about 1.07e9), 12 times the largest shipped grid
#: (the paper's Waymo grid, 1504 x 1504 x 40 = 9.0e7 voxels), and below int32's range, which
#: spconv's indices and the dense BEV maps' element counts use.
MAX_DENSE_VOXELS = 2 ** 30


def grid_size(point_range: Sequence[float], voxel_size: Sequence[float]) -> Tuple[int, int, int]:
    """Voxels per axis ``(nx, ny, nz)`` of ``point_range`` ``(xmin, ymin, zmin, xmax, ymax, zmax)``
    cut by ``voxel_size`` ``(dx, dy, dz)`` (metres, any one frame).

    Raises:
        ValueError: not 6 and 3 values, a voxel size <= 0, a max <= min, or a grid of more than
            :data:`MAX_DENSE_VOXELS` voxels (the message names ``voxel_size``).
    """
    r = [float(v) for v in point_range]
    v = [float(x) for x in voxel_size]
    if len(r) != 6 or len(v) != 3:
        raise ValueError(f"point_range needs 6 values and voxel_size 3, got {len(r)} and {len(v)}")
    if not all(x > 0 for x in v):
        raise ValueError(f"voxel_size must be > 0, got {v}")
    for a in range(3):
        if not r[a + 3] > r[a]:
            raise ValueError(f"point_range max must exceed min on axis {'xyz'[a]}: {r}")
    n = tuple(int(round((r[a + 3] - r[a]) / v[a])) for a in range(3))
    dense = math.prod(n)
    if dense > MAX_DENSE_VOXELS:
        raise ValueError(f"voxel_size {v} cuts point_range {r} into {n[0]} x {n[1]} x {n[2]} = {dense:.3g} "
                         f"voxels, more than the {MAX_DENSE_VOXELS:.3g} a grid may have (is voxel_size in metres?)")
    return n  # type: ignore[return-value]
