"""Losses of the dense heads: CornerNet focal loss on heatmaps, masked L1 on regressions, the BEV
corner loss of decoded boxes and the per-object cross entropy (heatmap heads); sigmoid focal loss
and smooth L1 (the anchor head)."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from cornerpoint3d.models.ops.corners import box_corners_bev

from cornerpoint3d.models.shared_batch import batch_count, batch_total

PROB_CLAMP = 1e-4


def clamped_sigmoid(logits: torch.Tensor) -> torch.Tensor:
    """Sigmoid clamped to ``[1e-4, 1 - 1e-4]`` (keeps the focal loss's logs finite)."""
    return torch.sigmoid(logits).clamp(PROB_CLAMP, 1 - PROB_CLAMP)


def heatmap_focal_loss(prob: torch.Tensor, target: torch.Tensor, alpha: float = 2.0, beta: float = 4.0
                       ) -> torch.Tensor:
    """CornerNet focal loss (penalty-reduced, as CenterNet/CenterPoint).

    ``-(sum_pos log(p)(1-p)^alpha + sum_neg log(1-p) p^alpha (1-gt)^beta) / max(num_pos, 1)``,
    positives where ``target == 1``. ``num_pos`` counts the whole batch, also when processes share
    it (:mod:`cornerpoint3d.models.shared_batch`).

    Args:
        prob: ``(B, C, H, W)`` predicted probabilities (already clamped away from 0 and 1).
        target: ``(B, C, H, W)`` Gaussian heatmap targets in [0, 1].
    """
    pos = target.eq(1).to(prob.dtype)
    neg = 1.0 - pos
    pos_term = (torch.log(prob) * (1 - prob) ** alpha * pos).sum()
    neg_term = (torch.log(1 - prob) * prob ** alpha * (1 - target) ** beta * neg).sum()
    num_pos = batch_total(pos.sum()).clamp(min=1.0)  # over the whole batch (shared_batch)
    return -(pos_term + neg_term) / num_pos


def masked_l1_loss(pred: torch.Tensor, target: torch.Tensor, code_weights: torch.Tensor) -> torch.Tensor:
    """Per-object L1 summed over objects, divided by ``max(#objects, 1)`` per channel, weighted, summed.

    ``#objects`` counts the whole batch, also when processes share it.

    Args:
        pred: ``(N, R)`` regressions gathered at the N target cells of the batch.
        target: ``(N, R)`` their targets.
        code_weights: ``(R,)`` weights of the channels.
    """
    per_channel = (pred - target).abs().sum(dim=0) / max(batch_count(pred.shape[0]), 1.0)
    return (per_channel * code_weights).sum()


def sigmoid_focal_loss(logits: torch.Tensor, target: torch.Tensor, weight: torch.Tensor, alpha: float = 0.25,
                       gamma: float = 2.0) -> torch.Tensor:
    """RetinaNet's sigmoid focal loss, summed: ``alpha_t (1 - p_t)^gamma BCE(logits, target)`` x ``weight``.

    Args:
        logits: ``(N, C)`` class logits; target: ``(N, C)`` one-hot (all zero for background).
        weight: ``(N,)`` per-row weights (0 for ignored rows).
    """
    p = torch.sigmoid(logits)
    p_t = p * target + (1 - p) * (1 - target)
    alpha_t = alpha * target + (1 - alpha) * (1 - target)
    bce = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    return (alpha_t * (1 - p_t) ** gamma * bce * weight[:, None]).sum()


def smooth_l1(diff: torch.Tensor, beta: float) -> torch.Tensor:
    """Elementwise smooth L1 of ``diff``: ``0.5 d^2 / beta`` below ``beta``, ``|d| - 0.5 beta`` above."""
    d = diff.abs()
    return torch.where(d < beta, 0.5 * d * d / beta, d - 0.5 * beta)


def bev_corner_loss(pred_boxes: torch.Tensor, gt_boxes: torch.Tensor) -> torch.Tensor:
    """Corner loss of decoded boxes, summed over the N objects and divided by ``max(#objects, 1)``.

    Per object: smooth L1 (beta 1) of the distance of each of the 4 BEV corners of
    ``pred_boxes`` ``(N, 7)`` to the same corner of ``gt_boxes`` ``(N, 7)`` or of the ground truth
    turned by pi (the nearer of the two, corner by corner: a box and its turn by pi are the same
    rectangle), averaged over the corners: OpenPCDet's ``get_corner_loss_lidar``
    (``pcdet/utils/loss_utils.py`` at commit 9292e93) on BEV corners. ``#objects`` counts the
    whole batch, also when processes share it. Differentiable in ``pred_boxes``; metres.
    """
    pred = box_corners_bev(pred_boxes)
    gt = box_corners_bev(gt_boxes.to(pred.dtype))
    flipped = torch.roll(gt, 2, dims=1)  # the corners of the box turned by pi, in the same order
    dist = torch.minimum(torch.linalg.norm(pred - gt, dim=-1), torch.linalg.norm(pred - flipped, dim=-1))
    return smooth_l1(dist, 1.0).mean(dim=1).sum() / max(batch_count(pred.shape[0]), 1.0)


def object_cross_entropy(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Cross entropy of ``logits`` ``(N, C)`` against class indices ``target`` ``(N,)``, summed over
    the N objects and divided by ``max(#objects, 1)`` (the whole batch, as :func:`masked_l1_loss`)."""
    return F.cross_entropy(logits, target, reduction="sum") / max(batch_count(logits.shape[0]), 1.0)
