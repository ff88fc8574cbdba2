"""Mean voxel feature encoder: a voxel's feature is the mean of its points."""

from __future__ import annotations

import torch
from torch import nn


class MeanVFE(nn.Module):
    """Average the real (non-padding) points of every voxel.

    Args:
        num_point_features: F, features per point (x, y, z, intensity, ...); voxels with more
            features use only their first F.
    """

    def __init__(self, num_point_features: int):
        super().__init__()
        self.out_channels = num_point_features

    def forward(self, voxels: torch.Tensor, num_points: torch.Tensor) -> torch.Tensor:
        """Args:
            voxels: ``(V, T, F)`` points per voxel, zero padded after ``num_points``.
            num_points: ``(V,)`` real points per voxel.

        Returns:
            ``(V, F)`` mean point of each voxel (LiDAR frame for the xyz features).
        """
        count = num_points.to(voxels.dtype).clamp(min=1.0).unsqueeze(1)
        return voxels[:, :, : self.out_channels].sum(dim=1) / count
