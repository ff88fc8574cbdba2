"""Max over gathered rows, without the gathered tensor: ``out[u] = max_j x[rows[u, j]]``.

RoI grid pooling (``models/roi_heads/voxel_pool.py``) takes, for every distinct grid cell, the
channel-wise max over the features of the (up to 27) voxels around it. Written as
``x[rows].amax(dim=1)`` it materialises a ``(U, 27, C)`` tensor (about 50 MB for an EdgeHead
batch), and the backward pass builds an equality mask of the same size and scatters it back
with ``index_put_``. :class:`GatherMax` walks the rows once and keeps, per output element, the
row that won; its backward adds each output gradient to that one row.

Ties: the first row in ``rows`` order wins and takes the whole gradient (``amax`` would split it
evenly among equal maxima). Rows are distinct voxels with real-valued features, so ties only
happen between copies of one row, e.g. the ``-inf`` "no voxel" row the caller pads with, whose
gradient is discarded anyway.

CPU tensors take the numba loops (one thread, a fixed order: the same sums on every run);
other devices take the plain torch formulation.
"""

from __future__ import annotations

from typing import Tuple

import numba
import numpy as np
import torch


@numba.njit(cache=True)
def _gather_max(x: np.ndarray, rows: np.ndarray, out: np.ndarray, arg: np.ndarray) -> None:
    n_out, n_rows = rows.shape
    channels = x.shape[1]
    for u in range(n_out):
        r0 = rows[u, 0]
        for c in range(channels):
            out[u, c] = x[r0, c]
            arg[u, c] = r0
        for j in range(1, n_rows):
            r = rows[u, j]
            for c in range(channels):
                v = x[r, c]
                if v > out[u, c]:
                    out[u, c] = v
                    arg[u, c] = r


@numba.njit(cache=True)
def _scatter_to_winners(grad: np.ndarray, arg: np.ndarray, dx: np.ndarray) -> None:
    n_out, channels = grad.shape
    for u in range(n_out):
        for c in range(channels):
            dx[arg[u, c], c] += grad[u, c]


class GatherMax(torch.autograd.Function):
    """``(x (N, C), rows (U, J) int64) -> (U, C)``: per row of ``rows``, the channel-wise max of
    the rows of ``x`` it names (every index in ``[0, N)``; ``J >= 1``)."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
        xs = x.detach().contiguous()
        out = torch.empty((rows.shape[0], xs.shape[1]), dtype=xs.dtype)
        arg = torch.empty((rows.shape[0], xs.shape[1]), dtype=torch.int64)
        if rows.shape[0]:
            _gather_max(xs.numpy(), rows.contiguous().numpy(), out.numpy(), arg.numpy())
        ctx.save_for_backward(arg)
        ctx.n_rows = xs.shape[0]
        return out

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor) -> Tuple[torch.Tensor, None]:
        (arg,) = ctx.saved_tensors
        dx = torch.zeros((ctx.n_rows, grad_out.shape[1]), dtype=grad_out.dtype)
        if arg.shape[0]:
            _scatter_to_winners(grad_out.detach().contiguous().numpy(), arg.numpy(), dx.numpy())
        return dx, None


def gather_max(x: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """``x[rows].amax(dim=1)`` (``x (N, C)``, ``rows (U, J)``), see the module doc."""
    if rows.shape[1] < 1:
        raise ValueError("gather_max needs at least one row per output")
    if x.device.type != "cpu" or x.dtype not in (torch.float32, torch.float64):
        return x[rows].amax(dim=1)
    return GatherMax.apply(x, rows.to(torch.int64))
