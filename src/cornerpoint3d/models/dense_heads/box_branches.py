"""The heatmap head's optional branches and losses on decoded boxes (``HeatmapHeadConfig``'s
``heading_coding: pi_periodic``, ``corner_loss_weight``, ``iou_score``), for both keypoints.

- ``dir`` (2 channels, with ``pi_periodic``): front/back logits, cross entropy towards the
  ground truth's bin (``heading_coding.front_back_targets``) at the regression cells.
- the corner loss (no channels): the codes at the regression cells are decoded into boxes
  (``KeypointCoder.decode``: torch ops, differentiable) and their BEV corners pulled to the
  ground truth's (``losses.bev_corner_loss``).
- ``iou`` (1 channel, with ``iou_score``): the IoU-aware score of AFDetV2 / CIA-SSD, as
  OpenPCDet implements it: target ``2 IoU - 1`` of the box the cell decodes to (detached) with
  its ground truth, L1 (``IouLossSparse`` in ``pcdet/utils/loss_utils.py`` at commit 9292e93);
  at test time ``score^(1 - beta) * clamp((iou + 1) / 2, 0, 1)^beta``
  (``USE_IOU_TO_RECTIFY_SCORE`` / ``IOU_RECTIFIER`` in ``pcdet/models/dense_heads/center_head.py``
  at commit b29f5f0). The IoU is the rotated BEV IoU of ``ops.iou``.

A branch exists (and adds weights to the state dict) only when its option is on.
"""

from __future__ import annotations

from typing import Dict, Optional

import torch

from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.config import HeatmapHeadConfig
from cornerpoint3d.models.dense_heads.heading_coding import NUM_DIR_BINS, front_back_targets
from cornerpoint3d.models.dense_heads.keypoint_coding import KeypointCoder
from cornerpoint3d.models.dense_heads.losses import bev_corner_loss, masked_l1_loss, object_cross_entropy
from cornerpoint3d.models.dense_heads.targets import HeadTargets, gather_codes
from cornerpoint3d.models.ops.iou import paired_bev_iou

DIRECTION = "dir"
IOU = "iou"


def extra_branches(cfg: HeatmapHeadConfig) -> Dict[str, int]:
    """``{branch: channels}`` of the options that are on (empty by default)."""
    branches = {}
    if cfg.heading_coding == "pi_periodic":
        branches[DIRECTION] = NUM_DIR_BINS
    if cfg.iou_score:
        branches[IOU] = 1
    return branches


def box_losses(cfg: HeatmapHeadConfig, coder: KeypointCoder, outputs: Dict[str, torch.Tensor], reg: HeadTargets,
               pred: torch.Tensor, grid: BEVGrid) -> Dict[str, torch.Tensor]:
    """The losses of the options that are on, unweighted: ``{"dir_loss", "corner_loss", "iou_loss"}``.

    Args:
        outputs: the head's outputs (``dir`` ``(B, 2, H, W)`` and ``iou`` ``(B, 1, H, W)`` when on).
        reg: the regression targets (with ``boxes``, the ground truth of each cell).
        pred: ``(N, R)`` the codes at ``reg``'s cells; decoded in float32 at least (the cast is
            differentiable; under float16 autocast the metres of a box would round to ~5 cm).
        grid: the BEV grid of the codes.
    """
    losses: Dict[str, torch.Tensor] = {}
    if not (DIRECTION in outputs or IOU in outputs or cfg.corner_loss_weight > 0):
        return losses
    if reg.boxes is None:
        raise ValueError("the losses on decoded boxes need the targets' ground-truth boxes (build_targets)")
    codes = pred if pred.dtype == torch.float64 else pred.float()
    gt = reg.boxes.to(codes.dtype)
    if DIRECTION in outputs:
        logits = gather_codes(outputs[DIRECTION], reg.batch_index, reg.cells)
        losses["dir_loss"] = object_cross_entropy(logits, front_back_targets(gt[:, 6]))
    decoded: Optional[torch.Tensor] = None
    if cfg.corner_loss_weight > 0:
        decoded = coder.decode(reg.cells, codes, grid)
        losses["corner_loss"] = bev_corner_loss(decoded, gt)
    if IOU in outputs:
        with torch.no_grad():
            boxes = coder.decode(reg.cells, codes.detach(), grid) if decoded is None else decoded.detach()
            target = 2 * paired_bev_iou(boxes, gt) - 1
        iou_pred = gather_codes(outputs[IOU], reg.batch_index, reg.cells)
        losses["iou_loss"] = masked_l1_loss(iou_pred, target[:, None].to(iou_pred.dtype),
                                            iou_pred.new_ones(1))
    return losses


def weighted_total(cfg: HeatmapHeadConfig, losses: Dict[str, torch.Tensor], total: torch.Tensor) -> torch.Tensor:
    """``total`` plus the weighted :func:`box_losses` (``total`` itself when there are none)."""
    weights = {"dir_loss": cfg.direction_weight, "corner_loss": cfg.corner_loss_weight, "iou_loss": cfg.iou_weight}
    for name, value in losses.items():
        total = total + weights[name] * value
    return total


def front_back_at(outputs: Dict[str, torch.Tensor], frame: int, cells: torch.Tensor) -> Optional[torch.Tensor]:
    """``(K,)`` front/back bins at the peak ``cells`` ``(K, 2)`` of ``frame`` (None without the ``dir`` branch)."""
    if DIRECTION not in outputs:
        return None
    return outputs[DIRECTION][frame][:, cells[:, 1], cells[:, 0]].argmax(dim=0)


def rescore(scores: torch.Tensor, outputs: Dict[str, torch.Tensor], frame: int, cells: torch.Tensor,
            beta: Optional[float]) -> torch.Tensor:
    """``(K,)`` ``scores`` of the peaks ``cells`` ``(K, 2)`` of ``frame``, rectified by the predicted
    IoU (``scores^(1 - beta) * iou^beta``); unchanged without the ``iou`` branch."""
    if IOU not in outputs or beta is None:
        return scores
    iou = ((outputs[IOU][frame, 0, cells[:, 1], cells[:, 0]].to(scores.dtype) + 1) / 2).clamp(0.0, 1.0)
    return torch.pow(scores, 1 - beta) * torch.pow(iou, beta)
