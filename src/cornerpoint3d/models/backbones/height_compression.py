"""Height compression: a sparse (C, D, H, W) volume becomes a dense (C*D, H, W) BEV map."""

from __future__ import annotations

import torch
from torch import nn


class HeightCompression(nn.Module):
    """Densify the backbone output and stack its z layers into channels.

    Args:
        channels: C of the sparse tensor.
        depth: D, its z depth.

    Attributes:
        out_channels: C * D; stride: 1 (x and y are kept).
    """

    def __init__(self, channels: int, depth: int):
        super().__init__()
        self.out_channels = channels * depth
        self.stride = 1

    def forward(self, sparse) -> torch.Tensor:
        """Args:
            sparse: ``SparseConvTensor`` with spatial shape ``(D, H, W)`` and C channels.

        Returns:
            ``(B, C*D, H, W)`` BEV features; channel index = c * D + d; H along y, W along x.
        """
        # scattered here rather than with ``sparse.dense()``, whose list-based indexing torch deprecates
        d, h, w = (int(v) for v in sparse.spatial_shape)
        feats, idx = sparse.features, sparse.indices.long()
        dense = feats.new_zeros((sparse.batch_size, d, h, w, feats.shape[1]))
        dense[idx[:, 0], idx[:, 1], idx[:, 2], idx[:, 3]] = feats
        b, c = sparse.batch_size, feats.shape[1]
        return dense.permute(0, 4, 1, 2, 3).reshape(b, c * d, h, w)
