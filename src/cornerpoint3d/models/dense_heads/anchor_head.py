"""SECOND's anchor head (OpenPCDet's ``AnchorHeadSingle`` / ``AnchorHeadTemplate``), on ``models.ops``.

Per BEV cell, every class has anchors of its size at yaw 0 and pi/2 (``ops.anchors``; A anchors
per cell in all). Three 1x1 convolutions give, per anchor, C class logits, the 7 residual box
codes (``ops.box_coder``) and the direction-bin logits (``dense_heads.direction``). Channel
``(a * K + k)`` of a map holds value k of anchor ``a = class * R + rotation``; flattened, the
anchors are class-major, each class's as ``ops.anchors`` lays them out ``(H, W, R)``.

Training: IoU assignment per class (``ops.assigner``: matched / unmatched thresholds, each box's
best anchors forced positive), sigmoid focal classification over the non-ignored anchors,
smooth-L1 regression with the heading through ``sin(p - t)``, cross-entropy direction bins, all
divided by the batch's number of positive anchors. Decoding: the best class score per anchor,
the residual decode, the direction bin, then the post-centre range and ``cfg.postprocess``
(``ops.postprocess.select``: class-agnostic rotated NMS). The detector's BEV grid is handed to :meth:`AnchorHead.loss` and
:meth:`AnchorHead.decode`, and the anchors are laid on it.
"""

from __future__ import annotations

import math
from typing import Dict, List, Sequence, Tuple

import torch
import torch.nn.functional as F
from torch import nn

from cornerpoint3d.models.batch import Detections
from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.config import AnchorHeadConfig, PostProcessConfig
from cornerpoint3d.models.dense_heads.direction import apply_direction, direction_targets
from cornerpoint3d.models.dense_heads.losses import sigmoid_focal_loss, smooth_l1
from cornerpoint3d.models.ops.anchors import AnchorClass, all_anchors
from cornerpoint3d.models.ops.assigner import AnchorTargets, assign_targets
from cornerpoint3d.models.ops.box_coder import ResidualCoder
from cornerpoint3d.models.ops.iou import bev_iou, nearest_bev_iou
from cornerpoint3d.models.ops.postprocess import select
from cornerpoint3d.models.shared_batch import batch_total

ROTATIONS = (0.0, math.pi / 2)
YAW = 6


def flatten_anchor_map(x: torch.Tensor, num_classes: int, rotations: int, k: int) -> torch.Tensor:
    """``(B, C * R * K, H, W)`` per-cell outputs -> ``(B, C * H * W * R, K)`` in the anchors' order."""
    b, _, h, w = x.shape
    return x.reshape(b, num_classes, rotations, k, h, w).permute(0, 1, 4, 5, 2, 3).reshape(b, -1, k)


class AnchorHead(nn.Module):
    """Args:
        in_channels: C of the BEV features.
        class_names: the classes, in label order; ``cfg.anchors`` must name them in this order.
        cfg: anchors, assignment, losses, decoding.
        post_centre_range: ``(6,)`` decoded centres outside ``[min, max]`` are dropped.

    Attributes:
        in_channels, num_classes, cfg, specs (the ``ops.anchors.AnchorClass`` of each class), coder.
    """

    def __init__(self, in_channels: int, class_names: Sequence[str], cfg: AnchorHeadConfig,
                 post_centre_range: List[float]):
        super().__init__()
        names = [a.name for a in cfg.anchors]
        if names != list(class_names):
            raise ValueError(f"anchors name {names}, but the classes are {list(class_names)} (same order)")
        self.cfg, self.in_channels, self.num_classes = cfg, in_channels, len(class_names)
        self.specs = [AnchorClass(a.name, a.size, a.bottom, ROTATIONS, a.matched_threshold, a.unmatched_threshold)
                      for a in cfg.anchors]
        self.coder = ResidualCoder()
        per_cell = self.num_classes * len(ROTATIONS)
        self.conv_cls = nn.Conv2d(in_channels, per_cell * self.num_classes, 1)
        self.conv_box = nn.Conv2d(in_channels, per_cell * self.coder.code_size, 1)
        self.conv_dir_cls = nn.Conv2d(in_channels, per_cell * cfg.num_dir_bins, 1)
        nn.init.constant_(self.conv_cls.bias, -math.log((1 - cfg.cls_bias_prior) / cfg.cls_bias_prior))
        nn.init.normal_(self.conv_box.weight, mean=0.0, std=0.001)
        weights = cfg.code_weights or [1.0] * self.coder.code_size
        self.register_buffer("code_weights", torch.tensor(weights, dtype=torch.float32), persistent=False)
        self.register_buffer("post_centre_range", torch.tensor(post_centre_range, dtype=torch.float32),
                             persistent=False)
        self._anchors: Dict[Tuple[BEVGrid, str], List[torch.Tensor]] = {}

    def anchors(self, grid: BEVGrid, device: torch.device) -> List[torch.Tensor]:
        """Per class ``(H * W * R, 7)`` anchors on ``grid`` (cached)."""
        key = (grid, str(device))
        if key not in self._anchors:
            extent = (grid.x_min, grid.y_min, 0.0, grid.x_min + grid.width * grid.cell_x,
                      grid.y_min + grid.height * grid.cell_y, 0.0)
            self._anchors[key] = all_anchors(self.specs, extent, (grid.height, grid.width), device)
        return self._anchors[key]

    def forward(self, bev: torch.Tensor) -> Dict[str, torch.Tensor]:
        """``bev`` ``(B, C, H, W)`` -> ``{"cls": (B, A*classes, H, W), "box": (B, A*7, H, W),
        "dir": (B, A*bins, H, W)}`` (A anchors per cell)."""
        return {"cls": self.conv_cls(bev), "box": self.conv_box(bev), "dir": self.conv_dir_cls(bev)}

    def _flat(self, outputs: Dict[str, torch.Tensor]) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        r = len(ROTATIONS)
        return (flatten_anchor_map(outputs["cls"], self.num_classes, r, self.num_classes),
                flatten_anchor_map(outputs["box"], self.num_classes, r, self.coder.code_size),
                flatten_anchor_map(outputs["dir"], self.num_classes, r, self.cfg.num_dir_bins))

    def targets(self, gt_boxes: torch.Tensor, gt_labels: torch.Tensor, grid: BEVGrid) -> AnchorTargets:
        """The assignment of one frame's boxes ``(M, 7)`` / labels ``(M,)`` to the anchors on ``grid``."""
        anchors = self.anchors(grid, gt_boxes.device)
        keep = (gt_boxes[:, 3] > 0) & (gt_boxes[:, 4] > 0)
        similarity = nearest_bev_iou if self.cfg.iou == "nearest" else bev_iou
        return assign_targets(anchors, self.specs, gt_boxes[keep].float(), gt_labels[keep].long(), self.coder,
                              similarity)

    def loss(self, outputs: Dict[str, torch.Tensor], gt_boxes: List[torch.Tensor], gt_labels: List[torch.Tensor],
             grid: BEVGrid) -> Dict[str, torch.Tensor]:
        """``{"loss", "cls_loss", "loc_loss", "dir_loss"}`` on ``grid`` against per-frame boxes / labels."""
        cls, box, dirs = self._flat(outputs)
        device = cls.device
        flat_anchors = torch.cat(self.anchors(grid, device))
        t = [self.targets(b.to(device), l.to(device), grid) for b, l in zip(gt_boxes, gt_labels)]
        labels = torch.stack([x.labels for x in t])  # (B, N)
        codes = torch.stack([x.box_codes for x in t])  # (B, N, 7)
        pos = labels > 0
        num_pos = batch_total(pos.sum().to(cls.dtype)).clamp(min=1.0)  # the whole batch (shared_batch)
        one_hot = torch.zeros_like(cls)
        one_hot[pos] = F.one_hot(labels[pos] - 1, self.num_classes).to(cls.dtype)
        cared = (labels >= 0).to(cls.dtype)
        cls_loss = sigmoid_focal_loss(cls.reshape(-1, self.num_classes), one_hot.reshape(-1, self.num_classes),
                                      cared.reshape(-1), self.cfg.focal_alpha, self.cfg.focal_gamma) / num_pos
        pred, target = box[pos], codes[pos].to(box.dtype)
        # the heading through sin(p - t) = sin p cos t - cos p sin t (OpenPCDet's add_sin_difference)
        p_yaw = torch.sin(pred[:, YAW]) * torch.cos(target[:, YAW])
        t_yaw = torch.cos(pred[:, YAW]) * torch.sin(target[:, YAW])
        diff = torch.cat([pred[:, :YAW] - target[:, :YAW], (p_yaw - t_yaw)[:, None]], dim=1)
        loc_loss = (smooth_l1(diff, self.cfg.smooth_l1_beta) * self.code_weights).sum() / num_pos
        gt_yaw = target[:, YAW] + flat_anchors[None].expand(len(t), -1, -1)[pos][:, YAW]
        dir_target = direction_targets(gt_yaw, self.cfg.dir_offset, self.cfg.num_dir_bins)
        dir_loss = F.cross_entropy(dirs[pos], dir_target, reduction="sum") / num_pos
        total = self.cfg.cls_weight * cls_loss + self.cfg.loc_weight * loc_loss + self.cfg.dir_weight * dir_loss
        return {"loss": total, "cls_loss": cls_loss.detach(), "loc_loss": loc_loss.detach(),
                "dir_loss": dir_loss.detach()}

    @torch.no_grad()
    def decode(self, outputs: Dict[str, torch.Tensor], grid: BEVGrid) -> List[Detections]:
        """Per frame: best class per anchor, residual decode, direction bin, range filter, rotated NMS."""
        return self._decode(outputs, grid, self.cfg.postprocess)

    @torch.no_grad()
    def proposals(self, outputs: Dict[str, torch.Tensor], grid: BEVGrid,
                  budget: PostProcessConfig) -> List[Detections]:
        """RoIs for a second stage: :meth:`decode` with ``budget`` in place of ``cfg.postprocess``
        (SECOND's proposal layer: NMS over all anchors)."""
        return self._decode(outputs, grid, budget)

    def _decode(self, outputs: Dict[str, torch.Tensor], grid: BEVGrid, post: PostProcessConfig) -> List[Detections]:
        cls, box, dirs = self._flat(outputs)
        anchors = torch.cat(self.anchors(grid, cls.device))
        results = []
        for i in range(cls.shape[0]):
            scores, labels = torch.sigmoid(cls[i].float()).max(dim=1)
            boxes = self.coder.decode(box[i].float(), anchors)
            boxes[:, YAW] = apply_direction(boxes[:, YAW], dirs[i].argmax(dim=1), self.cfg.dir_offset,
                                            self.cfg.dir_limit_offset, self.cfg.num_dir_bins)
            kept = select(boxes, scores, labels, post, centre_range=self.post_centre_range)
            results.append(Detections(boxes=boxes[kept], scores=scores[kept], labels=labels[kept].long()))
        return results
