"""RoI grid pooling from a sparse voxel tensor, in plain torch (CPU and CUDA alike).

Voxel R-CNN's voxel query (OpenPCDet's ``NeighborVoxelSAModuleMSG``, a CUDA-only op) finds
the non-empty voxels near each RoI grid point, runs a small PointNet on their features and
relative positions and max-pools. Here:

- the voxels queried are those of the ``3 x 3 x 3`` cells around the cell that holds the grid
  point (at the source stage's resolution), all of them (at most 27: no random sampling, so
  pooling is deterministic);
- a voxel is found by its ``(batch, z, y, x)`` index through sorted linear keys and
  ``torch.searchsorted`` (no dense volume: memory stays linear in the voxels at any scale);
- per voxel ``v`` with features ``f_v`` and centre ``c_v``, per grid point ``p``::

      pooled(p) = ReLU( max_v [BN(A f_v) + W (c_v - p) + b] ),   then Linear + BN + ReLU,

  the released head's feature and position MLPs (without the position branch's BatchNorm);
  because ``W (c_v - p) = W c_v - W p``, the max is taken over ``BN(A f_v) + W c_v`` and
  ``W p - b`` subtracted afterwards, so the max runs over the voxels' rows alone
  (``ops.gather_max``, which never builds the ``(points, 27, C)`` tensor).
  A grid point with no voxel around it pools zeros (an empty ball in OpenPCDet).

Voxel centres follow OpenPCDet's ``get_voxel_centers``: ``min + (index + 0.5) * voxel * stride``.
"""

from __future__ import annotations

from typing import Sequence

import numba
import numpy as np
import torch
from torch import nn

from cornerpoint3d.models.ops.gather_max import gather_max

#: the 27 neighbour offsets ``(dx, dy, dz)`` of the voxel query, in voxels of the source stage
NEIGHBOUR_OFFSETS = torch.stack(torch.meshgrid(*[torch.arange(-1, 2)] * 3, indexing="ij"), dim=-1).reshape(-1, 3)


@numba.njit(cache=True)
def _lexicographic(cells: np.ndarray) -> bool:
    """Whether the rows of ``cells (U, 4)`` are in lexicographic order (repeats allowed)."""
    for u in range(1, cells.shape[0]):
        for c in range(cells.shape[1]):
            if cells[u - 1, c] != cells[u, c]:
                if cells[u - 1, c] > cells[u, c]:
                    return False
                break
    return True


@numba.njit(cache=True)
def _neighbour_rows(sorted_keys: np.ndarray, rows: np.ndarray, cells: np.ndarray, offsets: np.ndarray,
                    d: int, h: int, w: int, missing: int, out: np.ndarray) -> None:
    """``out[u, j]``: row of voxel ``cells[u] + (0, offsets[j])``, ``missing`` if empty or outside.

    Cells in lexicographic ``(batch, z, y, x)`` order (as :meth:`VoxelGridPool._distinct_cells`
    gives them) are merged with the sorted keys: one offset moves every cell alike, so its queries
    come in key order and one forward pointer per offset finds them all. Other cells are searched
    one by one (binary search). Either way, the same rows."""
    n = sorted_keys.shape[0]
    ordered = _lexicographic(cells)
    pointer = np.zeros(offsets.shape[0], np.int64)
    for u in range(cells.shape[0]):
        b = cells[u, 0]
        for j in range(offsets.shape[0]):
            z = cells[u, 1] + offsets[j, 0]
            y = cells[u, 2] + offsets[j, 1]
            x = cells[u, 3] + offsets[j, 2]
            out[u, j] = missing
            if z < 0 or z >= d or y < 0 or y >= h or x < 0 or x >= w:
                continue
            key = ((b * d + z) * h + y) * w + x
            if ordered:  # the first position whose key is >= key, from where this offset's last query ended
                lo = pointer[j]
                while lo < n and sorted_keys[lo] < key:
                    lo += 1
                pointer[j] = lo
            else:  # the same position by binary search (torch.searchsorted's left side)
                lo, hi = 0, n
                while lo < hi:
                    mid = (lo + hi) // 2
                    if sorted_keys[mid] < key:
                        lo = mid + 1
                    else:
                        hi = mid
            if lo < n and sorted_keys[lo] == key:
                out[u, j] = rows[lo]


class SparseVoxelLookup:
    """Row of each ``(batch, z, y, x)`` voxel index of a sparse tensor (``-1`` where empty).

    Args:
        indices: ``(N, 4)`` int voxel indices ``(batch, z, y, x)`` of the tensor's rows.
        spatial_shape: ``(D, H, W)`` of the tensor.
    """

    def __init__(self, indices: torch.Tensor, spatial_shape: Sequence[int]):
        self.shape = [int(s) for s in spatial_shape]
        keys = self._keys(indices.long())
        self.sorted_keys, self.rows = torch.sort(keys)

    def _keys(self, idx: torch.Tensor) -> torch.Tensor:
        d, h, w = self.shape
        return ((idx[..., 0] * d + idx[..., 1]) * h + idx[..., 2]) * w + idx[..., 3]

    def find(self, query: torch.Tensor) -> torch.Tensor:
        """Rows ``(...)`` of voxel indices ``query`` ``(..., 4)`` ``(batch, z, y, x)``; -1 if empty or outside."""
        d, h, w = self.shape
        inside = ((query[..., 1] >= 0) & (query[..., 1] < d) & (query[..., 2] >= 0) & (query[..., 2] < h)
                  & (query[..., 3] >= 0) & (query[..., 3] < w))
        keys = self._keys(query)
        if self.sorted_keys.numel() == 0:
            return torch.full_like(keys, -1)
        pos = torch.searchsorted(self.sorted_keys, keys).clamp(max=self.sorted_keys.numel() - 1)
        hit = inside & (self.sorted_keys[pos] == keys)
        return torch.where(hit, self.rows[pos], torch.full_like(pos, -1))

    def neighbours(self, cells: torch.Tensor, offsets: torch.Tensor, missing: int = -1) -> torch.Tensor:
        """``(U, J)`` rows of the voxels ``cells (U, 4) (batch, z, y, x) + (0, offsets (J, 3) (dz, dy, dx))``,
        ``missing`` where empty or outside: :meth:`find` of those indices, without building them
        (one loop on CPU)."""
        if cells.device.type != "cpu":
            query = torch.cat([cells[:, None, :1].expand(-1, offsets.shape[0], 1),
                               cells[:, None, 1:] + offsets.to(cells)[None]], dim=-1)
            rows = self.find(query)
            return torch.where(rows >= 0, rows, torch.full_like(rows, missing))
        out = torch.empty((cells.shape[0], offsets.shape[0]), dtype=torch.int64)
        d, h, w = self.shape
        _neighbour_rows(self.sorted_keys.numpy(), self.rows.numpy(), cells.long().contiguous().numpy(),
                        offsets.long().contiguous().numpy(), d, h, w, int(missing), out.numpy())
        return out


class VoxelGridPool(nn.Module):
    """Pool one sparse stage's features at RoI grid points (see the module doc).

    Args:
        in_channels: C of the stage's voxel features.
        out_channels: C of the pooled features.
        point_range: ``(6,)`` the voxel grid's point range (metres).
        voxel_size: ``(3,)`` the input voxel size ``(x, y, z)`` (metres).
        stride_zyx: the stage's stride in input voxels, ``(z, y, x)``.
    """

    def __init__(self, in_channels: int, out_channels: int, point_range: Sequence[float],
                 voxel_size: Sequence[float], stride_zyx: Sequence[int]):
        super().__init__()
        cell = [voxel_size[0] * stride_zyx[2], voxel_size[1] * stride_zyx[1], voxel_size[2] * stride_zyx[0]]
        self.register_buffer("cell", torch.tensor(cell, dtype=torch.float32), persistent=False)
        self.register_buffer("origin", torch.tensor(point_range[:3], dtype=torch.float32), persistent=False)
        self.feature = nn.Linear(in_channels, out_channels, bias=False)
        self.feature_norm = nn.BatchNorm1d(out_channels)
        self.position = nn.Linear(3, out_channels)
        self.out = nn.Sequential(nn.Linear(out_channels, out_channels, bias=False), nn.BatchNorm1d(out_channels),
                                 nn.ReLU())
        self.out_channels = out_channels

    def voxel_centres(self, indices: torch.Tensor) -> torch.Tensor:
        """``(N, 3)`` metres ``(x, y, z)`` of voxel indices ``(N, 4)`` ``(batch, z, y, x)``."""
        xyz = indices[:, [3, 2, 1]].to(self.cell.dtype)
        return self.origin + (xyz + 0.5) * self.cell

    def forward(self, stage, points: torch.Tensor, batch_index: torch.Tensor) -> torch.Tensor:
        """Args:
            stage: the sparse tensor (``features (N, C_in)``, ``indices (N, 4)``, ``spatial_shape``).
            points: ``(R, G, 3)`` grid points (metres, the frame of the voxels).
            batch_index: ``(R,)`` frame of each RoI in the batch.

        Returns:
            ``(R, G, out_channels)`` pooled features.
        """
        r, g, _ = points.shape
        flat_points = points.reshape(-1, 3)
        indices = stage.indices.long()
        feats = self.feature_norm(self.feature(stage.features))
        per_voxel = feats + self.position(self.voxel_centres(indices)) - self.position.bias
        # row N is "no voxel": -inf never wins the max
        per_voxel = torch.cat([per_voxel, per_voxel.new_full((1, per_voxel.shape[1]), float("-inf"))])
        # the neighbourhood depends only on the grid point's cell: pool once per distinct cell
        cells, inverse = self._distinct_cells(flat_points, batch_index.long()[:, None].expand(r, g).reshape(-1),
                                              stage.spatial_shape)
        rows = SparseVoxelLookup(indices, stage.spatial_shape).neighbours(  # (U, 27), offsets (dz, dy, dx)
            cells, NEIGHBOUR_OFFSETS.flip(-1), missing=per_voxel.shape[0] - 1)
        best = gather_max(per_voxel, rows)[inverse]  # (R*G, C)
        offset = flat_points @ self.position.weight.t() - self.position.bias
        pooled = torch.relu(best - offset)  # -inf (no voxel around) -> 0
        return self.out(pooled).reshape(r, g, self.out_channels)

    def _distinct_cells(self, points: torch.Tensor, frame: torch.Tensor, spatial_shape: Sequence[int]):
        """``(distinct cells (U, 4) (batch, z, y, x), index (P,) of each point's cell)``.

        Cells are clamped to two beyond the grid on each side: a cell further out has no voxel
        within one cell either, so clamping keeps every neighbourhood as it is."""
        d, h, w = (int(v) for v in spatial_shape)
        xyz = torch.floor((points - self.origin) / self.cell).long()
        x = xyz[:, 0].clamp(-2, w + 1) + 2
        y = xyz[:, 1].clamp(-2, h + 1) + 2
        z = xyz[:, 2].clamp(-2, d + 1) + 2
        key = ((frame * (d + 4) + z) * (h + 4) + y) * (w + 4) + x
        distinct, inverse = torch.unique(key, return_inverse=True)
        x, rest = distinct % (w + 4), distinct // (w + 4)
        y, rest = rest % (h + 4), rest // (h + 4)
        z, f = rest % (d + 4), rest // (d + 4)
        return torch.stack([f, z - 2, y - 2, x - 2], dim=1), inverse
