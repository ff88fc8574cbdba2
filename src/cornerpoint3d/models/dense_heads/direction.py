"""SECOND's direction classifier: which half-turn a heading lies in (OpenPCDet's ``dir_cls``).

The residual coder regresses the heading through ``sin(p - t)``, blind to a turn of pi, so a
classifier picks the bin: with ``n`` bins of width ``2 pi / n`` (2 bins: pi) and the offset
``o`` (pi/4), the bin of a heading ``r`` is ``floor(((r - o) mod 2 pi) / (2 pi / n))``; decoding
puts the regressed heading into the chosen bin: ``((r - o) mod_l period) + o + period * bin``,
with ``mod_l`` the period wrap starting at ``limit_offset * period`` (OpenPCDet's
``limit_period(r - o, limit_offset, period)``). Headings in radians, LiDAR frame
(``geometry.boxes``).
"""

from __future__ import annotations

import math

import torch


def limit_period(value: torch.Tensor, offset: float, period: float) -> torch.Tensor:
    """``value`` wrapped into ``[-offset * period, (1 - offset) * period)`` (OpenPCDet's ``limit_period``)."""
    return value - torch.floor(value / period + offset) * period


def direction_targets(yaw: torch.Tensor, offset: float, num_bins: int) -> torch.Tensor:
    """``(N,)`` int64 bins of headings ``yaw`` ``(N,)``."""
    rot = limit_period(yaw - offset, 0.0, 2 * math.pi)
    return torch.floor(rot / (2 * math.pi / num_bins)).long().clamp(0, num_bins - 1)


def apply_direction(yaw: torch.Tensor, bins: torch.Tensor, offset: float, limit_offset: float,
                    num_bins: int) -> torch.Tensor:
    """Headings ``(N,)``: the regressed ``yaw`` ``(N,)`` moved into the predicted ``bins`` ``(N,)``."""
    period = 2 * math.pi / num_bins
    return limit_period(yaw - offset, limit_offset, period) + offset + period * bins.to(yaw.dtype)
