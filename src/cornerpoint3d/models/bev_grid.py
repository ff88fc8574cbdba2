"""The BEV grid of a detector's dense features: where each feature cell lies in metres.

It belongs to the detector (``detectors.single_stage``), which derives it from what its
parts declare (the backbones' output shape and stride) and hands it to every part that
needs it (heads, the sensor-direction neck).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class BEVGrid:
    """Geometry of the BEV feature map (LiDAR frame after the data-integration shifts).

    Attributes:
        x_min, y_min: point-range minimum in metres.
        cell_x, cell_y: metres per feature cell (voxel size x stride).
        width, height: W (x cells) and H (y cells); features are ``(B, C, H, W)``.
    """

    x_min: float
    y_min: float
    cell_x: float
    cell_y: float
    width: int
    height: int

    def to_cells(self, xy: torch.Tensor) -> torch.Tensor:
        """Metres ``(N, 2)`` -> feature units ``(N, 2)`` (cell ``(i, j)`` spans ``[i, i + 1) x [j, j + 1)``)."""
        mn = xy.new_tensor([self.x_min, self.y_min])
        return (xy - mn) / xy.new_tensor([self.cell_x, self.cell_y])

    def to_metres(self, uv: torch.Tensor) -> torch.Tensor:
        """Feature units ``(N, 2)`` -> metres ``(N, 2)``."""
        return uv * uv.new_tensor([self.cell_x, self.cell_y]) + uv.new_tensor([self.x_min, self.y_min])
