"""Pairwise rotated-box overlap in torch: exact BEV intersection, BEV IoU, 3D IoU (any device).

The intersection of two convex quadrilaterals is a convex polygon whose vertices are the
corners of each box inside the other and the crossings of their edges; those (at most 24
candidates per pair) are ordered by angle about their mean and summed with the shoelace
formula, all pairs at once, in float64. Same result as the numba clipping of
:mod:`cornerpoint3d.geometry.iou` (the CPU owner, used by the evaluator) up to rounding
(~1e-9 m^2); not differentiable. Pairs whose bounding circles are apart are never computed.

Boxes are LiDAR boxes ``(x, y, z, l, w, h, yaw)`` (centre; z up; see ``geometry.boxes``).
"""

from __future__ import annotations

import torch

from cornerpoint3d.models.ops.corners import box_corners_bev

#: A point this close (metres) outside a box still counts as inside (touching / identical boxes).
INSIDE_TOLERANCE = 1e-9
#: Pairs computed at once (bounds the temporaries: ~2 kB per pair).
PAIR_CHUNK = 1 << 16


def _cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """z of the cross product of 2D vectors ``(..., 2)``."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _inside(points: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """``(P, K)`` whether points ``(P, K, 2)`` lie in the BEV rectangle of boxes ``(P, 7)``."""
    d = points - boxes[:, None, :2]
    c, s = torch.cos(boxes[:, 6])[:, None], torch.sin(boxes[:, 6])[:, None]
    along = d[..., 0] * c + d[..., 1] * s
    left = -d[..., 0] * s + d[..., 1] * c
    return ((along.abs() <= boxes[:, None, 3] / 2 + INSIDE_TOLERANCE)
            & (left.abs() <= boxes[:, None, 4] / 2 + INSIDE_TOLERANCE))


def _edge_crossings(ca: torch.Tensor, cb: torch.Tensor):
    """Crossings ``(P, 16, 2)`` of the 4 edges of ``ca`` with the 4 of ``cb`` (corners ``(P, 4, 2)``) and their mask."""
    r = torch.roll(ca, -1, dims=1) - ca  # (P, 4, 2) edge vectors of a
    s = torch.roll(cb, -1, dims=1) - cb
    denom = _cross(r[:, :, None], s[:, None, :])  # (P, 4, 4)
    qp = cb[:, None, :, :] - ca[:, :, None, :]  # (P, 4, 4, 2)
    safe = torch.where(denom == 0, torch.ones_like(denom), denom)
    t = _cross(qp, s[:, None, :, :]) / safe
    u = _cross(qp, r[:, :, None, :]) / safe
    ok = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    points = ca[:, :, None, :] + t[..., None] * r[:, :, None, :]
    return points.reshape(-1, 16, 2), ok.reshape(-1, 16)


def _polygon_area(points: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Area ``(P,)`` of the convex hull of the valid ``points`` ``(P, K, 2)`` (all on its boundary)."""
    count = valid.sum(dim=1)
    w = valid.to(points.dtype)[..., None]
    centre = (points * w).sum(dim=1) / count.clamp(min=1)[:, None].to(points.dtype)
    rel = points - centre[:, None, :]
    angle = torch.atan2(rel[..., 1], rel[..., 0]).masked_fill(~valid, float("inf"))
    order = angle.argsort(dim=1)
    rel = rel.gather(1, order[..., None].expand_as(rel))
    valid = valid.gather(1, order)
    rel = torch.where(valid[..., None], rel, rel[:, :1, :])  # unused slots repeat the first vertex
    area = 0.5 * _cross(rel, torch.roll(rel, -1, dims=1)).sum(dim=1)
    return torch.where(count >= 3, area.clamp(min=0), torch.zeros_like(area))


def paired_bev_intersection(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """BEV intersection areas ``(P,)`` of box pairs ``a[i]``, ``b[i]`` (both ``(P, 7)``), float64."""
    a, b = a.double(), b.double()
    ca, cb = box_corners_bev(a), box_corners_bev(b)
    crossings, crossing_ok = _edge_crossings(ca, cb)
    points = torch.cat([ca, cb, crossings], dim=1)
    valid = torch.cat([_inside(ca, b), _inside(cb, a), crossing_ok], dim=1)
    return _polygon_area(points, valid)


def paired_bev_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Rotated BEV IoU ``(P,)`` of box pairs ``a[i]``, ``b[i]`` (both ``(P, 7)``), in ``a``'s dtype
    (0 where the union is 0)."""
    inter = paired_bev_intersection(a, b)
    union = (a[:, 3] * a[:, 4]).double().abs() + (b[:, 3] * b[:, 4]).double().abs() - inter
    iou = torch.where(union > 0, inter / torch.where(union > 0, union, torch.ones_like(union)), torch.zeros_like(union))
    return iou.to(a.dtype)


def _overlapping_pairs(a: torch.Tensor, b: torch.Tensor):
    """Index pairs ``(ia, ib)`` of boxes whose BEV bounding circles overlap (the others have area 0)."""
    ra = torch.linalg.norm(a[:, 3:5].double(), dim=1) / 2
    rb = torch.linalg.norm(b[:, 3:5].double(), dim=1) / 2
    dist = torch.cdist(a[:, :2].double(), b[:, :2].double())
    return torch.nonzero(dist < ra[:, None] + rb[None, :], as_tuple=True)


def bev_intersection(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise BEV intersection areas ``(N, M)`` (float64) of boxes ``a`` ``(N, 7)`` and ``b`` ``(M, 7)``."""
    out = torch.zeros(a.shape[0], b.shape[0], dtype=torch.float64, device=a.device)
    if a.shape[0] == 0 or b.shape[0] == 0:
        return out
    ia, ib = _overlapping_pairs(a, b)
    for start in range(0, ia.numel(), PAIR_CHUNK):
        i, j = ia[start:start + PAIR_CHUNK], ib[start:start + PAIR_CHUNK]
        out[i, j] = paired_bev_intersection(a[i], b[j])
    return out


def _iou(inter: torch.Tensor, size_a: torch.Tensor, size_b: torch.Tensor) -> torch.Tensor:
    """``inter / (A + B - inter)`` for ``(N, M)`` intersections and ``(N,)``, ``(M,)`` sizes; 0 where the union is 0."""
    union = size_a[:, None] + size_b[None, :] - inter
    return torch.where(union > 0, inter / torch.where(union > 0, union, torch.ones_like(union)), torch.zeros_like(union))


def bev_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise rotated BEV IoU ``(N, M)`` of boxes ``(N, 7)``, ``(M, 7)``, in ``a``'s dtype."""
    inter = bev_intersection(a, b)
    area_a = (a[:, 3] * a[:, 4]).double().abs()
    area_b = (b[:, 3] * b[:, 4]).double().abs()
    return _iou(inter, area_a, area_b).to(a.dtype)


def height_overlap(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Vertical overlap ``(N, M)`` (float64) of the ``[z - h/2, z + h/2]`` spans of ``a``, ``b``."""
    a, b = a.double(), b.double()
    lo = torch.maximum((a[:, 2] - a[:, 5] / 2)[:, None], (b[:, 2] - b[:, 5] / 2)[None, :])
    hi = torch.minimum((a[:, 2] + a[:, 5] / 2)[:, None], (b[:, 2] + b[:, 5] / 2)[None, :])
    return (hi - lo).clamp(min=0)


def iou_3d(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise 3D IoU ``(N, M)`` of boxes ``(N, 7)``, ``(M, 7)`` (as ``geometry.iou.iou_3d_lidar``), in ``a``'s dtype."""
    inter = bev_intersection(a, b) * height_overlap(a, b)
    vol_a = (a[:, 3] * a[:, 4] * a[:, 5]).double()
    vol_b = (b[:, 3] * b[:, 4] * b[:, 5]).double()
    return _iou(inter, vol_a, vol_b).to(a.dtype)


def _rect_area(rects: torch.Tensor) -> torch.Tensor:
    """Areas ``(N,)`` of axis-aligned rectangles ``(N, 4)`` ``(x_min, y_min, x_max, y_max)``."""
    return (rects[:, 2] - rects[:, 0]) * (rects[:, 3] - rects[:, 1])


def nearest_bev_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise axis-aligned BEV IoU ``(N, M)`` after turning each box to its nearest axis.

    A box whose heading is nearer to +-y than to +-x swaps ``l`` and ``w``; the IoU of the
    resulting axis-aligned rectangles is what SECOND / OpenPCDet's anchor assignment uses by
    default (``boxes3d_nearest_bev_iou``): cheap, and exact for the axis-aligned anchors.
    """

    def aligned(boxes: torch.Tensor) -> torch.Tensor:
        yaw = torch.remainder(boxes[:, 6].double() + torch.pi / 4, torch.pi) - torch.pi / 4  # [-pi/4, 3pi/4)
        turned = (yaw > torch.pi / 4)[:, None]
        half = torch.where(turned, boxes[:, [4, 3]].double(), boxes[:, [3, 4]].double()) / 2
        return torch.cat([boxes[:, :2].double() - half, boxes[:, :2].double() + half], dim=1)

    ra, rb = aligned(a), aligned(b)
    lo = torch.maximum(ra[:, None, :2], rb[None, :, :2])
    hi = torch.minimum(ra[:, None, 2:], rb[None, :, 2:])
    inter = (hi - lo).clamp(min=0).prod(dim=-1)
    return _iou(inter, _rect_area(ra), _rect_area(rb)).to(a.dtype)
