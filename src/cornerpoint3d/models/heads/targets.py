"""Training targets of a dense head: Gaussian heatmaps + regression codes at the anchor cells."""

from __future__ import annotations

from dataclasses import dataclass
from typing import List

import torch

from cornerpoint3d.models.heads.anchor_coding import AnchorCoder
from cornerpoint3d.models.heads.gaussian import draw_gaussian, heatmap_radius


@dataclass
class HeadTargets:
    """Targets of one batch.

    Attributes:
        heatmap: ``(B, C, H, W)`` Gaussian heatmaps, one channel per class, peak 1 at the anchor cells.
        batch_index: ``(N,)`` int64 frame of each target object (all frames together).
        cells: ``(N, 2)`` int64 ``(x, y)`` anchor cells.
        codes: ``(N, R)`` regression codes.
    """

    heatmap: torch.Tensor
    batch_index: torch.Tensor
    cells: torch.Tensor
    codes: torch.Tensor


def build_targets(coder: AnchorCoder, gt_boxes: List[torch.Tensor], gt_labels: List[torch.Tensor],
                  num_classes: int, overlap: float, min_radius: int, max_objects: int,
                  device: torch.device) -> HeadTargets:
    """Encode the ground truth of every frame.

    Boxes with a non-positive length or width are skipped; at most ``max_objects`` per frame
    are kept (in their given order). The Gaussian radius uses the box's length and width in
    feature cells (CenterPoint's rule), for both anchors.

    Args:
        gt_boxes: per frame ``(M_i, 7)`` boxes.
        gt_labels: per frame ``(M_i,)`` class indices in ``[0, num_classes)``.
    """
    bm = coder.bev_map
    heatmap = torch.zeros((len(gt_boxes), num_classes, bm.height, bm.width), device=device)
    batch_index, cells, codes = [], [], []
    for b, (boxes, labels) in enumerate(zip(gt_boxes, gt_labels)):
        boxes = boxes.to(device)
        labels = labels.to(device).long()
        keep = (boxes[:, 3] > 0) & (boxes[:, 4] > 0)
        boxes, labels = boxes[keep][:max_objects], labels[keep][:max_objects]
        if boxes.shape[0] == 0:
            continue
        if labels.min() < 0 or labels.max() >= num_classes:
            raise ValueError(f"frame {b}: class index out of [0, {num_classes}): {labels.tolist()}")
        enc = coder.encode(boxes)
        lengths = (boxes[:, 3] / bm.cell_x).tolist()
        widths = (boxes[:, 4] / bm.cell_y).tolist()
        for (cx, cy), label, lc, wc in zip(enc.cells.tolist(), labels.tolist(), lengths, widths):
            draw_gaussian(heatmap[b, label], cx, cy, heatmap_radius(lc, wc, overlap, min_radius))
        batch_index.append(torch.full((boxes.shape[0],), b, dtype=torch.int64, device=device))
        cells.append(enc.cells)
        codes.append(enc.codes)
    if not cells:
        return HeadTargets(heatmap, torch.zeros(0, dtype=torch.int64, device=device),
                           torch.zeros((0, 2), dtype=torch.int64, device=device),
                           torch.zeros((0, coder.code_size), device=device))
    return HeadTargets(heatmap, torch.cat(batch_index), torch.cat(cells), torch.cat(codes))


def gather_codes(code_map: torch.Tensor, batch_index: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
    """``(N, R)`` values of ``code_map`` ``(B, R, H, W)`` at frames ``batch_index`` and cells ``(x, y)``."""
    return code_map[batch_index, :, cells[:, 1], cells[:, 0]]
