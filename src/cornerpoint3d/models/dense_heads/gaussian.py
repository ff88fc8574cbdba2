"""Heatmap Gaussians: CornerNet's size-adaptive radius and the splatting of a peak.

``gaussian_radius`` reproduces the radius used by CenterPoint (OpenPCDet's
``centernet_utils.gaussian_radius``), *including its inherited CornerNet quirk*:
each of the three quadratics ``a r^2 + b r + c = 0`` (the paper's appendix cases
(a) both corners outside, (b) both inside, (c) one in one out) is "solved" as
``(b + sqrt(b^2 - 4ac)) / 2`` instead of ``(-b + sqrt(b^2 - 4ac)) / (2a)``.
The result is therefore not the radius that guarantees the overlap, but it is what
the published models were trained with; with overlap 0.1 the third case is always
the smallest. Checks (OpenPCDet at commit 8caccce,
``pcdet/models/model_utils/centernet_utils.py`` and ``dense_heads/center_head.py``'s
``max(min_radius, int(radius))``): a 3.9 x 1.6 m car on 0.05 m voxels at stride 4 gives
5.23 -> 5 cells; a 4.8 x 2.1 m car on 0.1 m voxels at stride 8 gives 1.67, clamped to the
minimum radius 2.
"""

from __future__ import annotations

import math

import torch


def gaussian_radius(length: float, width: float, overlap: float = 0.1) -> float:
    """CornerNet/CenterPoint radius (with the ``/2`` quirk) of a box ``length x width`` in cells."""
    h, w, o = float(length), float(width), float(overlap)
    a1, b1, c1 = 1.0, h + w, w * h * (1 - o) / (1 + o)
    r1 = (b1 + math.sqrt(max(b1 * b1 - 4 * a1 * c1, 0.0))) / 2
    a2, b2, c2 = 4.0, 2 * (h + w), (1 - o) * w * h
    r2 = (b2 + math.sqrt(max(b2 * b2 - 4 * a2 * c2, 0.0))) / 2
    a3, b3, c3 = 4 * o, -2 * o * (h + w), (o - 1) * w * h
    r3 = (b3 + math.sqrt(max(b3 * b3 - 4 * a3 * c3, 0.0))) / 2
    return min(r1, r2, r3)


def heatmap_radius(length_cells: float, width_cells: float, overlap: float, min_radius: int) -> int:
    """``max(min_radius, int(gaussian_radius(...)))``: the radius actually drawn, in cells."""
    return max(int(min_radius), int(gaussian_radius(length_cells, width_cells, overlap)))


def gaussian_kernel(radius: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """``(2r+1, 2r+1)`` Gaussian with sigma = (2r+1)/6, peak 1, values below float eps * max set to 0."""
    sigma = (2 * radius + 1) / 6.0
    r = torch.arange(-radius, radius + 1, device=device, dtype=dtype)
    g = torch.exp(-(r[None, :] ** 2 + r[:, None] ** 2) / (2 * sigma * sigma))
    g[g < torch.finfo(dtype).eps * g.max()] = 0
    return g


def draw_gaussian(heatmap: torch.Tensor, cx: int, cy: int, radius: int) -> None:
    """Splat a peak at cell ``(cx, cy)`` of ``heatmap`` ``(H, W)`` in place (element-wise max).

    The kernel is cropped at the map borders; a peak outside the map draws nothing.
    """
    height, width = heatmap.shape
    if not (0 <= cx < width and 0 <= cy < height):
        return
    g = gaussian_kernel(radius, heatmap.device, heatmap.dtype)
    left, right = min(cx, radius), min(width - cx, radius + 1)
    top, bottom = min(cy, radius), min(height - cy, radius + 1)
    patch = heatmap[cy - top: cy + bottom, cx - left: cx + right]
    kern = g[radius - top: radius + bottom, radius - left: radius + right]
    torch.maximum(patch, kern, out=patch)
