"""Rotated BEV non-maximum suppression (greedy, class-agnostic) using the exact polygon IoU.

The pairwise BEV IoU comes from :func:`cornerpoint3d.geometry.iou.bev_iou` (exact convex
clipping, numba, float64, CPU); boxes are copied to the CPU for it, and the kept indices
are returned on the boxes' device.
"""

from __future__ import annotations

import numpy as np
import torch

from cornerpoint3d.geometry.iou import bev_iou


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
    order = torch.argsort(scores, descending=True)[:pre_max]
    bev = boxes[order][:, [0, 1, 3, 4, 6]].detach().cpu().double().numpy()
    iou = bev_iou(bev, bev, frame="lidar")
    n = bev.shape[0]
    suppressed = np.zeros(n, dtype=bool)
    keep = []
    for i in range(n):
        if suppressed[i]:
            continue
        keep.append(i)
        if len(keep) >= post_max:
            break
        suppressed |= iou[i] > iou_threshold
    return order[torch.as_tensor(keep, dtype=torch.int64, device=boxes.device)]
