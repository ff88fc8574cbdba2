"""Training targets of a RoI head: sample RoIs from the proposals and label them (OpenPCDet's
``ProposalTargetLayer``, used by the released EdgeHead).

Per frame: the 3D IoU of each proposal with the frame's ground truth of the same class; the
best match gives the proposal's IoU and box. Up to ``rois_per_frame`` are sampled
(``ops.sampler``): foreground at ``fg_iou`` or above (at most ``fg_fraction`` of them),
background below it, ``hard_bg_fraction`` of the background from the hard part (IoU at or above
``hard_bg_iou``). Without replacement (OpenPCDet repeats RoIs to fill 128; fewer come back here).

Labels: the IoU-guided classification target (0 below ``cls_iou_low``, 1 above ``cls_iou_high``,
linear between) and the regression codes of ``roi_heads.edge_coding`` with their mask (IoU above
``fg_iou``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional

import torch

from cornerpoint3d.models.config import EdgeHeadConfig
from cornerpoint3d.models.ops.iou import iou_3d
from cornerpoint3d.models.ops.sampler import sample_rois
from cornerpoint3d.models.roi_heads.edge_coding import encode_edge_targets


@dataclass
class RoiTargets:
    """The sampled RoIs of a batch and their targets (rows of all frames, in frame order).

    Attributes:
        rois: per frame ``(K_i, 7)`` sampled RoIs.
        labels: per frame ``(K_i,)`` their class indices.
        iou: ``(K,)`` 3D IoU with the best-matching ground-truth box (0 without one).
        cls_target: ``(K,)`` IoU-guided classification target in [0, 1].
        reg_target: ``(K, 3)`` regression codes (zeros where ``reg_mask`` is False).
        reg_mask: ``(K,)`` which RoIs the regression loss sees.
    """

    rois: List[torch.Tensor]
    labels: List[torch.Tensor]
    iou: torch.Tensor
    cls_target: torch.Tensor
    reg_target: torch.Tensor
    reg_mask: torch.Tensor


def iou_guided_target(iou: torch.Tensor, low: float, high: float) -> torch.Tensor:
    """``(N,)`` 0 below ``low``, 1 above ``high``, ``(iou - low) / (high - low)`` between."""
    return ((iou - low) / (high - low)).clamp(0.0, 1.0)


def best_matches(rois: torch.Tensor, labels: torch.Tensor, gt_boxes: torch.Tensor, gt_labels: torch.Tensor):
    """``(best IoU (N,), index of that ground-truth box (N,))`` of RoIs against same-class boxes."""
    n = rois.shape[0]
    if gt_boxes.shape[0] == 0 or n == 0:
        return rois.new_zeros(n), torch.zeros(n, dtype=torch.int64, device=rois.device)
    iou = iou_3d(rois.float(), gt_boxes.float())
    iou = iou.masked_fill(labels[:, None] != gt_labels[None, :], 0.0)
    return iou.max(dim=1)


def assign_roi_targets(proposals: List[torch.Tensor], proposal_labels: List[torch.Tensor],
                       gt_boxes: List[torch.Tensor], gt_labels: List[torch.Tensor], cfg: EdgeHeadConfig,
                       generator: Optional[torch.Generator] = None) -> RoiTargets:
    """Sample and label RoIs for every frame (see the module doc).

    Args:
        proposals, proposal_labels: per frame ``(N_i, 7)`` first-stage boxes and ``(N_i,)`` classes.
        gt_boxes, gt_labels: per frame ``(M_i, 7)`` and ``(M_i,)``.
        cfg: the head's sampling and target settings.
        generator: for the random draws (the global generator when None).
    """
    rois, labels, ious, gts = [], [], [], []
    for boxes, lab, gt, gl in zip(proposals, proposal_labels, gt_boxes, gt_labels):
        gt, gl = gt.to(boxes), gl.to(lab.device).long()
        iou, match = best_matches(boxes, lab, gt, gl)
        picked = sample_rois(iou, cfg.rois_per_frame, cfg.fg_fraction, cfg.fg_iou, cfg.fg_iou, generator,
                             hard_bg_threshold=cfg.hard_bg_iou, hard_fraction=cfg.hard_bg_fraction).index
        rois.append(boxes[picked])
        labels.append(lab[picked])
        ious.append(iou[picked])
        gts.append(gt[match[picked]] if gt.shape[0] else boxes[picked])
    iou, gt = torch.cat(ious), torch.cat(gts)
    flat_rois = torch.cat(rois)
    reg_mask = iou > cfg.fg_iou
    reg = torch.zeros((flat_rois.shape[0], 3), dtype=flat_rois.dtype, device=flat_rois.device)
    if bool(reg_mask.any()):
        reg[reg_mask] = encode_edge_targets(flat_rois[reg_mask], gt[reg_mask], cfg.target, cfg.corner_origin)
    return RoiTargets(rois=rois, labels=labels, iou=iou,
                      cls_target=iou_guided_target(iou, cfg.cls_iou_low, cfg.cls_iou_high),
                      reg_target=reg, reg_mask=reg_mask)
