"""Rotated BEV non-maximum suppression (greedy, class-agnostic), fast with thousands of boxes.

Greedy NMS by decreasing score: a box is suppressed when its BEV IoU with a kept,
higher-scored box is above the threshold. :func:`rotated_nms` computes the IoU only where
it is needed, in one numba loop (CPU, float64): only for a kept box against the
not-yet-suppressed, lower-scored boxes whose centres lie within reach along x (a sweep over
the boxes sorted by x) whose bounding circles meet (a pair farther apart than the two radii
cannot overlap: its IoU is 0) and whose areas are close enough for the IoU to pass the
threshold (it is at most the smaller area over the larger). The pairwise area is ``geometry.iou.rect_intersection_area``, the kernel of the
dense matrix, and the IoU the same float64 expression as ``geometry.iou.iou_from_intersection``,
so the kept indices are exactly those of :func:`rotated_nms_dense` (the N x N matrix NMS it
replaces, kept as the reference): ``tests/test_models_ops.py`` checks it, and
``benchmarks/nms_speed.py`` times both.

Boxes are copied to the CPU; the kept indices come back on the boxes' device.
"""

from __future__ import annotations

import numpy as np
import torch

from cornerpoint3d.geometry.iou import bev_iou, rect_intersection_area
from cornerpoint3d.geometry.kernel_cache import kernel

#: Extra reach of the x sweep (relative and absolute), so that rounding never hides a candidate pair.
_REACH_SLACK = 1e-9
#: Relative margin of the area-ratio bound on the IoU (far above float64 rounding).
_AREA_SLACK = 1e-9


@kernel
def _sweep_window(sorted_x: np.ndarray, x: float, reach: float):
    """``[lo, hi)``: the positions in ``sorted_x`` within ``reach`` (plus slack) of ``x``."""
    span = reach * (1.0 + _REACH_SLACK) + _REACH_SLACK
    return np.searchsorted(sorted_x, x - span, "left"), np.searchsorted(sorted_x, x + span, "right")


@kernel
def greedy_nms_kernel(bev: np.ndarray, iou_threshold: float, post_max: int) -> np.ndarray:
    """Kept rows of ``bev`` ``(N, 5)`` LiDAR BEV rows ``(x, y, l, w, yaw)``, sorted by decreasing score.

    Returns their indices (increasing), at most ``post_max``. With a non-finite row every
    pair is tested (the sweep needs finite centres), as the dense matrix does.
    """
    n = bev.shape[0]
    x = bev[:, 0].copy()
    radius = 0.5 * np.sqrt(bev[:, 2] * bev[:, 2] + bev[:, 3] * bev[:, 3])
    finite = np.all(np.isfinite(bev))
    reach = radius.max() if n > 0 else 0.0
    order_x = np.argsort(x, kind="mergesort")
    if not finite:  # every pair, in index order (the sorted copies then follow that order)
        order_x = np.arange(n)
    sorted_x = x[order_x]
    sorted_y = bev[order_x, 1].copy()
    sorted_radius = radius[order_x]
    area = np.abs(bev[:, 2] * bev[:, 3])
    suppressed = np.zeros(n, dtype=np.bool_)
    disjoint_ok = iou_threshold >= 0.0  # an IoU of 0 suppresses nothing
    keep = np.empty(n, dtype=np.int64)
    ca = np.empty((4, 2))
    cb = np.empty((4, 2))
    k = 0
    for i in range(n):
        if suppressed[i]:
            continue
        keep[k] = i
        k += 1
        if k >= post_max:
            break
        lo, hi = 0, n
        if finite:
            lo, hi = _sweep_window(sorted_x, x[i], radius[i] + reach)
        for t in range(lo, hi):
            if disjoint_ok:  # bounding circles apart: no overlap, IoU 0, never suppressed
                # (read from the x-sorted copies: a sequential scan, the rows only for the few left)
                dx, dy = sorted_x[t] - x[i], sorted_y[t] - bev[i, 1]
                gap = (radius[i] + sorted_radius[t]) * (1.0 + _REACH_SLACK) + _REACH_SLACK
                if dx * dx + dy * dy > gap * gap:
                    continue
            j = order_x[t]
            if j <= i or suppressed[j]:
                continue
            # IoU <= min(area) / max(area) (the intersection is at most the smaller box, the union
            # at least the larger): boxes too different in size cannot pass the threshold
            if disjoint_ok and min(area[i], area[j]) < iou_threshold * (1.0 - _AREA_SLACK) * max(area[i], area[j]):
                continue
            inter = rect_intersection_area(bev[i, 0], bev[i, 1], bev[i, 2], bev[i, 3], bev[i, 4],
                                           bev[j, 0], bev[j, 1], bev[j, 2], bev[j, 3], bev[j, 4], ca, cb)
            union = area[i] + area[j] - inter
            iou = inter / union if union > 0 else 0.0
            if iou > iou_threshold:
                suppressed[j] = True
    return keep[:k]


def _bev_rows_by_score(boxes: torch.Tensor, scores: torch.Tensor, pre_max: int):
    """The ``pre_max`` best-scored boxes' order ``(K,)`` and their BEV rows ``(K, 5)`` as float64 numpy."""
    order = torch.argsort(scores, descending=True)[:pre_max]
    bev = boxes[order][:, [0, 1, 3, 4, 6]].detach().cpu().double().numpy()
    return order, np.ascontiguousarray(bev)


def rotated_nms(boxes: torch.Tensor, scores: torch.Tensor, iou_threshold: float,
                pre_max: int, post_max: int) -> torch.Tensor:
    """Indices (into ``boxes``, by decreasing score) of the boxes kept.

    A box is suppressed when its BEV IoU with a kept, higher-scored box is above
    ``iou_threshold``. Only the ``pre_max`` best-scored boxes enter; at most ``post_max`` leave.

    Args:
        boxes: ``(N, 7)`` boxes ``(x, y, z, l, w, h, yaw)``.
        scores: ``(N,)``.
    """
    if boxes.shape[0] == 0:
        return torch.zeros(0, dtype=torch.int64, device=boxes.device)
    order, bev = _bev_rows_by_score(boxes, scores, pre_max)
    keep = greedy_nms_kernel(bev, float(iou_threshold), int(post_max))
    return order[torch.as_tensor(keep, dtype=torch.int64, device=boxes.device)]


def rotated_nms_dense(boxes: torch.Tensor, scores: torch.Tensor, iou_threshold: float,
                      pre_max: int, post_max: int) -> torch.Tensor:
    """:func:`rotated_nms` through the full ``(K, K)`` IoU matrix (the reference: slow, ~1.7 s at K = 4096)."""
    if boxes.shape[0] == 0:
        return torch.zeros(0, dtype=torch.int64, device=boxes.device)
    order, bev = _bev_rows_by_score(boxes, scores, pre_max)
    iou = bev_iou(bev, bev, frame="lidar")
    suppressed = np.zeros(bev.shape[0], dtype=bool)
    keep = []
    for i in range(bev.shape[0]):
        if suppressed[i]:
            continue
        keep.append(i)
        if len(keep) >= post_max:
            break
        suppressed |= iou[i] > iou_threshold
    return order[torch.as_tensor(keep, dtype=torch.int64, device=boxes.device)]
