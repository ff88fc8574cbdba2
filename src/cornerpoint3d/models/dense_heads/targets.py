"""Training targets of a dense head: Gaussian heatmaps + regression codes at the keypoint cells."""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional

import torch

from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.dense_heads.keypoint_coding import KeypointCoder
from cornerpoint3d.models.dense_heads.gaussian import draw_gaussian, heatmap_radius


@dataclass
class HeadTargets:
    """Targets of one batch.

    Attributes:
        heatmap: ``(B, C, H, W)`` Gaussian heatmaps, one channel per class, peak 1 at the keypoint cells.
        batch_index: ``(N,)`` int64 frame of each target object (all frames together).
        cells: ``(N, 2)`` int64 ``(x, y)`` keypoint cells.
        codes: ``(N, R)`` regression codes.
        boxes: ``(N, 7)`` the ground-truth box of each target (metres, the frame of the grid), for
            the losses on decoded boxes and the front/back classifier; None where not kept.
    """

    heatmap: torch.Tensor
    batch_index: torch.Tensor
    cells: torch.Tensor
    codes: torch.Tensor
    boxes: Optional[torch.Tensor] = None


def build_targets(coder: KeypointCoder, grid: BEVGrid, gt_boxes: List[torch.Tensor], gt_labels: List[torch.Tensor],
                  num_classes: int, overlap: float, min_radius: int, max_objects: int,
                  device: torch.device) -> HeadTargets:
    """Encode the ground truth of every frame on the BEV ``grid``.

    Boxes with a non-positive length or width are skipped; at most ``max_objects`` per frame
    are kept (in their given order). The Gaussian radius uses the box's length and width in
    feature cells (CenterPoint's rule), for both keypoints.

    Args:
        gt_boxes: per frame ``(M_i, 7)`` boxes.
        gt_labels: per frame ``(M_i,)`` class indices in ``[0, num_classes)``.
    """
    bm = grid
    heatmap = torch.zeros((len(gt_boxes), num_classes, bm.height, bm.width), device=device)
    batch_index, cells, codes, kept = [], [], [], []
    for b, (boxes, labels) in enumerate(zip(gt_boxes, gt_labels)):
        boxes = boxes.to(device)
        labels = labels.to(device).long()
        keep = (boxes[:, 3] > 0) & (boxes[:, 4] > 0)
        boxes, labels = boxes[keep][:max_objects], labels[keep][:max_objects]
        if boxes.shape[0] == 0:
            continue
        if labels.min() < 0 or labels.max() >= num_classes:
            raise ValueError(f"frame {b}: class index out of [0, {num_classes}): {labels.tolist()}")
        enc = coder.encode(boxes, grid)
        lengths = (boxes[:, 3] / bm.cell_x).tolist()
        widths = (boxes[:, 4] / bm.cell_y).tolist()
        for (cx, cy), label, lc, wc in zip(enc.cells.tolist(), labels.tolist(), lengths, widths):
            draw_gaussian(heatmap[b, label], cx, cy, heatmap_radius(lc, wc, overlap, min_radius))
        batch_index.append(torch.full((boxes.shape[0],), b, dtype=torch.int64, device=device))
        cells.append(enc.cells)
        codes.append(enc.codes)
        kept.append(boxes.float())
    if not cells:
        return HeadTargets(heatmap, torch.zeros(0, dtype=torch.int64, device=device),
                           torch.zeros((0, 2), dtype=torch.int64, device=device),
                           torch.zeros((0, coder.code_size), device=device), torch.zeros((0, 7), device=device))
    return HeadTargets(heatmap, torch.cat(batch_index), torch.cat(cells), torch.cat(codes), torch.cat(kept))


def neighbourhood_targets(targets: HeadTargets, radius: int, width: int, height: int) -> HeadTargets:
    """Regression targets at every cell within Chebyshev distance ``radius`` of each keypoint cell.

    CenterPoint supervises the codes at the keypoint cell only and trusts the heatmap peak to land
    there. A neighbouring cell that wins the peak then decodes with untrained codes. For a centre
    this costs little (neighbours lie inside the object and see the same points); for a corner,
    whose neighbours lie half outside the object, it is the common case and the decoded box is
    far off (see ``HeatmapHeadConfig.regression_radius``). Every code except the sub-cell offset is
    independent of the cell (z, log size, yaw and the corner-to-centre vector are properties of
    the box), so a neighbour's codes are the keypoint's with the offset re-measured from that cell:
    ``offset' = offset - (dx, dy)``, in ``[-radius, 1 + radius)``. Cells outside the map are
    skipped; a cell claimed by several objects keeps the object whose keypoint is nearest
    to the cell's centre (ties: the earlier object), so each cell has one target.

    Args:
        targets: keypoint-cell targets (:func:`build_targets`).
        radius: 0 returns ``targets`` unchanged.
        width, height: W and H of the feature map.

    Returns:
        The same heatmap with ``batch_index``, ``cells``, ``codes`` (and ``boxes``, when given)
        for all the kept cells.
    """
    if radius < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    if radius == 0 or targets.cells.shape[0] == 0:
        return targets
    device = targets.cells.device
    steps = torch.arange(-radius, radius + 1, device=device)
    shifts = torch.stack(torch.meshgrid(steps, steps, indexing="xy"), dim=-1).reshape(-1, 2)  # (S, 2) (dx, dy)
    n, s = targets.cells.shape[0], shifts.shape[0]
    cells = (targets.cells[:, None, :] + shifts[None]).reshape(n * s, 2)
    codes = targets.codes[:, None, :].repeat(1, s, 1)
    codes[:, :, 0:2] -= shifts[None].to(codes.dtype)
    codes = codes.reshape(n * s, -1)
    batch_index = targets.batch_index[:, None].expand(n, s).reshape(-1)
    owner = torch.arange(n, device=device)[:, None].expand(n, s).reshape(-1)  # the object of each cell
    # distance from the keypoint to the cell centre (keypoint = cell + offset)
    dist = (codes[:, 0:2] - 0.5).norm(dim=1)
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < width) & (cells[:, 1] >= 0) & (cells[:, 1] < height)
    cells, codes, batch_index, dist, owner = cells[inside], codes[inside], batch_index[inside], dist[inside], owner[inside]
    # one target per cell: sort by distance (stable: earlier object first), then by cell key
    key = (batch_index * height + cells[:, 1]) * width + cells[:, 0]
    order = torch.argsort(dist, stable=True)
    order = order[torch.argsort(key[order], stable=True)]
    key_sorted = key[order]
    first = torch.ones_like(key_sorted, dtype=torch.bool)
    first[1:] = key_sorted[1:] != key_sorted[:-1]
    keep = order[first]
    boxes = None if targets.boxes is None else targets.boxes[owner[keep]]
    return HeadTargets(targets.heatmap, batch_index[keep], cells[keep], codes[keep], boxes)


def gather_codes(code_map: torch.Tensor, batch_index: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
    """``(N, R)`` values of ``code_map`` ``(B, R, H, W)`` at frames ``batch_index`` and cells ``(x, y)``."""
    return code_map[batch_index, :, cells[:, 1], cells[:, 0]]
