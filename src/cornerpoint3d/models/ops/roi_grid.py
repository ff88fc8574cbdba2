"""Regular grids of points inside rotated 3D boxes (the RoI grid of a Voxel R-CNN style RoI head).

The point ``(i, j, k)`` of a ``G x G x G`` grid in a box ``(x, y, z, l, w, h, yaw)`` lies at the
local offset ``((i + 0.5) / G - 0.5) * l`` along the heading, ``((j + 0.5) / G - 0.5) * w`` to the
left and ``((k + 0.5) / G - 0.5) * h`` up from the centre, rotated by ``yaw`` about z
(``geometry.boxes`` conventions). Points are ordered with ``i`` slowest and ``k`` fastest.
"""

from __future__ import annotations

import torch

from cornerpoint3d.models.ops.corners import rotate


def local_grid(grid_size: int, like: torch.Tensor) -> torch.Tensor:
    """``(G^3, 3)`` unit-box offsets in ``(-0.5, 0.5)``, dtype/device of ``like``."""
    t = (torch.arange(grid_size, dtype=like.dtype, device=like.device) + 0.5) / grid_size - 0.5
    i, j, k = torch.meshgrid(t, t, t, indexing="ij")
    return torch.stack([i, j, k], dim=-1).reshape(-1, 3)


def roi_grid_points(rois: torch.Tensor, grid_size: int) -> torch.Tensor:
    """Grid points ``(R, G^3, 3)`` in the frame of ``rois`` ``(R, 7)`` (see the module doc)."""
    local = local_grid(grid_size, rois)[None] * rois[:, None, 3:6]  # (R, G^3, 3)
    xy = rotate(local[..., :2], rois[:, None, 6]) + rois[:, None, :2]
    return torch.cat([xy, local[..., 2:] + rois[:, None, 2:3]], dim=-1)
