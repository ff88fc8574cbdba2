"""Sensor-direction channels: the unit BEV direction from the sensor to each feature cell.

A convolution cannot tell where the sensor is, but which corner of a box is the nearest
depends on it (e.g. the two ends of the one visible side of a car abreast of the sensor);
this neck appends that direction as two input channels of the head (``head.sensor_direction``).
"""

from __future__ import annotations

from typing import Sequence, Tuple

import torch
from torch import nn

from cornerpoint3d.models.bev_grid import BEVGrid

SENSOR_DIRECTION_CHANNELS = 2


def sensor_direction_map(grid: BEVGrid, origin: Tuple[float, float], like: torch.Tensor) -> torch.Tensor:
    """``(1, 2, H, W)`` unit BEV vector from ``origin`` (the sensor, metres) to each cell centre of ``grid``.

    Dtype and device of ``like`` (``(..., H, W)``); zero at the sensor's own cell centre.
    """
    h, w = like.shape[-2:]
    ys, xs = torch.meshgrid(torch.arange(h, device=like.device, dtype=like.dtype) + 0.5,
                            torch.arange(w, device=like.device, dtype=like.dtype) + 0.5, indexing="ij")
    x = xs * grid.cell_x + grid.x_min - origin[0]
    y = ys * grid.cell_y + grid.y_min - origin[1]
    r = torch.sqrt(x * x + y * y).clamp(min=1e-6)
    return torch.stack([x / r, y / r])[None]


class SensorDirection(nn.Module):
    """Append the two sensor-direction channels to BEV features (no weights).

    Args:
        in_channels: C of the BEV features.
        origin: the sensor's BEV position in metres (the frame origin by default).
    """

    def __init__(self, in_channels: int, origin: Sequence[float] = (0.0, 0.0)):
        super().__init__()
        self.origin: Tuple[float, float] = (float(origin[0]), float(origin[1]))
        self.out_channels = in_channels + SENSOR_DIRECTION_CHANNELS
        self.stride = 1

    def forward(self, bev: torch.Tensor, grid: BEVGrid) -> torch.Tensor:
        """``(B, C, H, W)`` on ``grid`` -> ``(B, C + 2, H, W)``."""
        return torch.cat([bev, sensor_direction_map(grid, self.origin, bev).expand(bev.shape[0], -1, -1, -1)], dim=1)
