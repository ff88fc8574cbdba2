"""SECOND's anchors: per class, one box of the class's size at every BEV cell and each rotation.

Anchors lie at the centres of the ``(H, W)`` cells of the feature map that covers the
point range's BEV extent (cell ``(iy, ix)`` at ``x_min + (ix + 0.5) * cell_x``, likewise y);
their centre height is the class's bottom height plus half its height (boxes are centred,
``geometry.boxes``). Layout of one class's anchors: ``(H, W, R, 7)`` flattened to
``(H * W * R, 7)`` in that order (y, then x, then rotation), so the head's per-cell outputs
``(R * code, H, W)`` line up after a permute to ``(H, W, R, code)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Sequence, Tuple

import torch


@dataclass(frozen=True)
class AnchorClass:
    """The anchors and matching thresholds of one class.

    Attributes:
        name: class name.
        size: ``(l, w, h)`` metres (the source dataset's mean size, as SECOND).
        bottom: height of the anchor's bottom face (metres, in the points frame).
        rotations: yaws of the anchors at each cell (radians): SECOND's ``(0, pi/2)``.
        matched_threshold: an anchor whose IoU with a box of the class reaches this is positive.
        unmatched_threshold: below this it is background; in between it is ignored.
    """

    name: str
    size: Tuple[float, float, float]
    bottom: float
    rotations: Tuple[float, ...] = (0.0, math.pi / 2)
    matched_threshold: float = 0.6
    unmatched_threshold: float = 0.45

    def __post_init__(self) -> None:
        if len(self.size) != 3 or any(s <= 0 for s in self.size):
            raise ValueError(f"anchor size must be three positive (l, w, h), got {self.size}")
        if not self.rotations:
            raise ValueError("an anchor class needs at least one rotation")
        if not 0.0 <= self.unmatched_threshold <= self.matched_threshold <= 1.0:
            raise ValueError(f"need 0 <= unmatched_threshold ({self.unmatched_threshold}) <= matched_threshold "
                             f"({self.matched_threshold}) <= 1")


def class_anchors(spec: AnchorClass, point_range: Sequence[float], feature_size: Tuple[int, int],
                  device: torch.device = torch.device("cpu")) -> torch.Tensor:
    """Anchors ``(H * W * R, 7)`` (float32) of one class on an ``(H, W)`` feature map over ``point_range``.

    Args:
        spec: the class.
        point_range: ``(x_min, y_min, z_min, x_max, y_max, z_max)``.
        feature_size: ``(H, W)`` cells along y and x.
    """
    h, w = feature_size
    x_min, y_min, _, x_max, y_max, _ = (float(v) for v in point_range)
    cell_x, cell_y = (x_max - x_min) / w, (y_max - y_min) / h
    ys = y_min + (torch.arange(h, dtype=torch.float64, device=device) + 0.5) * cell_y
    xs = x_min + (torch.arange(w, dtype=torch.float64, device=device) + 0.5) * cell_x
    rot = torch.tensor(spec.rotations, dtype=torch.float64, device=device)
    gy, gx, gr = torch.meshgrid(ys, xs, rot, indexing="ij")  # (H, W, R)
    size = torch.tensor(spec.size, dtype=torch.float64, device=device).expand(*gy.shape, 3)
    z = torch.full_like(gy, spec.bottom + spec.size[2] / 2)
    anchors = torch.cat([gx[..., None], gy[..., None], z[..., None], size, gr[..., None]], dim=-1)
    return anchors.reshape(-1, 7).float()


def all_anchors(specs: Sequence[AnchorClass], point_range: Sequence[float], feature_size: Tuple[int, int],
                device: torch.device = torch.device("cpu")) -> List[torch.Tensor]:
    """:func:`class_anchors` of every class, in the order of ``specs``."""
    return [class_anchors(s, point_range, feature_size, device) for s in specs]
