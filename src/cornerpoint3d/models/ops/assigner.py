"""SECOND's IoU-based anchor target assignment (OpenPCDet's ``AxisAlignedTargetAssigner``).

Per class, the class's anchors are matched with the ground-truth boxes of that class only:

- an anchor whose best IoU reaches the class's ``matched_threshold`` is positive, matched to
  that box;
- an anchor whose best IoU is below ``unmatched_threshold`` is background;
- any other anchor is ignored (no classification loss);
- every box also claims its best anchor(s) (all anchors tying its highest IoU, when that is
  above 0), even below ``matched_threshold``, so that no box is left without a positive: a
  claimed anchor is positive whatever its own thresholds say.

The IoU is a callable (default :func:`~cornerpoint3d.models.ops.iou.nearest_bev_iou`,
OpenPCDet's default; :func:`~cornerpoint3d.models.ops.iou.bev_iou` for the rotated one).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, List, Sequence

import torch

from cornerpoint3d.models.ops.anchors import AnchorClass
from cornerpoint3d.models.ops.box_coder import ResidualCoder
from cornerpoint3d.models.ops.iou import nearest_bev_iou

IGNORE = -1
BACKGROUND = 0


@dataclass
class AnchorTargets:
    """Targets of all anchors of one frame (the classes' anchors concatenated in order).

    Attributes:
        labels: ``(A,)`` int64: ``-1`` ignored, ``0`` background, ``c + 1`` positive of class ``c``.
        gt_index: ``(A,)`` int64 index of the matched ground-truth box (``-1`` unless positive).
        box_codes: ``(A, code_size)`` residual codes of the matched box (zeros unless positive).
    """

    labels: torch.Tensor
    gt_index: torch.Tensor
    box_codes: torch.Tensor

    @property
    def positive(self) -> torch.Tensor:
        """``(A,)`` bool: the anchors with a box."""
        return self.labels > 0


def _match_one_class(anchors: torch.Tensor, gt: torch.Tensor, spec: AnchorClass,
                     similarity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]):
    """``(labels in {-1, 0, 1}, gt index)`` ``(A,)`` of one class's anchors against its boxes ``(G, 7)``."""
    n = anchors.shape[0]
    labels = torch.full((n,), IGNORE, dtype=torch.int64, device=anchors.device)
    match = torch.full((n,), -1, dtype=torch.int64, device=anchors.device)
    if gt.shape[0] == 0:
        labels[:] = BACKGROUND
        return labels, match
    iou = similarity(anchors, gt).float()  # (A, G)
    best, best_gt = iou.max(dim=1)
    labels[best < spec.unmatched_threshold] = BACKGROUND
    positive = best >= spec.matched_threshold
    labels[positive], match[positive] = 1, best_gt[positive]
    gt_best = iou.max(dim=0).values  # (G,)
    claimed_anchor, claiming_gt = torch.nonzero((iou == gt_best[None]) & (gt_best[None] > 0), as_tuple=True)
    labels[claimed_anchor], match[claimed_anchor] = 1, claiming_gt
    return labels, match


def assign_targets(anchors: Sequence[torch.Tensor], specs: Sequence[AnchorClass], gt_boxes: torch.Tensor,
                   gt_labels: torch.Tensor, coder: ResidualCoder,
                   similarity: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] = nearest_bev_iou) -> AnchorTargets:
    """Targets of one frame's anchors.

    Args:
        anchors: per class, ``(A_c, 7)`` anchors (``anchors.all_anchors``), in the order of ``specs``.
        specs: the classes (thresholds).
        gt_boxes: ``(G, 7)`` ground-truth boxes.
        gt_labels: ``(G,)`` 0-based class indices into ``specs``.
        coder: codes the matched boxes against their anchors.
        similarity: pairwise IoU ``(A, 7), (G, 7) -> (A, G)``.
    """
    labels: List[torch.Tensor] = []
    matches: List[torch.Tensor] = []
    for c, (class_anchors, spec) in enumerate(zip(anchors, specs)):
        own = torch.nonzero(gt_labels == c, as_tuple=True)[0]
        lab, match = _match_one_class(class_anchors, gt_boxes[own], spec, similarity)
        labels.append(torch.where(lab > 0, lab + c, lab))
        global_match = torch.full_like(match, -1)
        global_match[match >= 0] = own[match[match >= 0]]
        matches.append(global_match)
    label, gt_index, flat = torch.cat(labels), torch.cat(matches), torch.cat(list(anchors))
    codes = torch.zeros(flat.shape[0], coder.code_size, dtype=flat.dtype, device=flat.device)
    pos = label > 0
    codes[pos] = coder.encode(gt_boxes[gt_index[pos]].to(flat.dtype), flat[pos])
    return AnchorTargets(labels=label, gt_index=gt_index, box_codes=codes)
