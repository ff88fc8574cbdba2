"""EdgeHead: a RoI head that refines first-stage boxes by their closest vertex and yaw.

From the EdgeHead paper and the authors' released ``SECONDEdgeHead_corner_102`` (Voxel R-CNN
layout): a ``G x G x G`` grid in each rotated RoI (``ops.roi_grid``) pools features from the
sparse backbone's later stages (``roi_heads.voxel_pool``); the flattened grid goes through a
shared two-layer MLP, then a classification branch (one IoU-guided logit) and a regression
branch (``(t_x, t_y, t_yaw)`` of ``roi_heads.edge_coding``), two layers each. z, l, w and h stay
the first stage's. The final boxes go through ``cfg.postprocess`` (``ops.postprocess.select``:
one class-agnostic rotated NMS).

Used by :class:`~cornerpoint3d.models.detectors.two_stage.TwoStageDetector`:
``assign_targets`` (training) -> ``forward`` -> ``loss`` (``zero_loss`` for a step without RoIs),
or ``forward`` -> ``decode``.
"""

from __future__ import annotations

from typing import Dict, List, Sequence

import torch
import torch.nn.functional as F
from torch import nn

from cornerpoint3d.models.backbones.sparse_backbone import SparseFeatures
from cornerpoint3d.models.batch import Detections
from cornerpoint3d.models.config import EdgeHeadConfig, GridConfig, PostProcessConfig
from cornerpoint3d.models.dense_heads.losses import smooth_l1
from cornerpoint3d.models.ops.postprocess import select
from cornerpoint3d.models.ops.roi_grid import roi_grid_points
from cornerpoint3d.models.roi_heads.edge_coding import CODE_SIZE, decode_edge_boxes
from cornerpoint3d.models.roi_heads.proposal_targets import RoiTargets, assign_roi_targets
from cornerpoint3d.models.roi_heads.voxel_pool import VoxelGridPool
from cornerpoint3d.models.shared_batch import batch_count


def _mlp(in_channels: int, channels: int, dropout: float = 0.0) -> List[nn.Module]:
    """Linear (no bias) + BN + ReLU, [Dropout], Linear (no bias) + BN + ReLU."""
    layers: List[nn.Module] = [nn.Linear(in_channels, channels, bias=False), nn.BatchNorm1d(channels), nn.ReLU()]
    if dropout > 0:
        layers.append(nn.Dropout(dropout))
    return layers + [nn.Linear(channels, channels, bias=False), nn.BatchNorm1d(channels), nn.ReLU()]


class EdgeHead(nn.Module):
    """Args:
        cfg: the head (``type: edgehead``).
        stage_channels: channels of the sparse backbone's four stages.
        stage_strides_zyx: their strides in input voxels, ``(z, y, x)`` each.
        voxel_grid: the detector's voxel grid (point range, voxel size).

    Attributes:
        cfg; pools (one :class:`VoxelGridPool` per ``cfg.pool_stages`` entry).
    """

    def __init__(self, cfg: EdgeHeadConfig, stage_channels: Sequence[int],
                 stage_strides_zyx: Sequence[Sequence[int]], voxel_grid: GridConfig):
        super().__init__()
        self.cfg = cfg
        self.pools = nn.ModuleList(
            VoxelGridPool(stage_channels[s - 1], cfg.pool_channels, voxel_grid.point_range, voxel_grid.voxel_size,
                          stage_strides_zyx[s - 1]) for s in cfg.pool_stages)
        flat = cfg.grid_size ** 3 * cfg.pool_channels * len(cfg.pool_stages)
        self.shared = nn.Sequential(*_mlp(flat, cfg.fc_channels, cfg.dropout))
        self.cls_branch = nn.Sequential(*_mlp(cfg.fc_channels, cfg.fc_channels), nn.Linear(cfg.fc_channels, 1))
        self.reg_branch = nn.Sequential(*_mlp(cfg.fc_channels, cfg.fc_channels),
                                        nn.Linear(cfg.fc_channels, CODE_SIZE))
        nn.init.normal_(self.reg_branch[-1].weight, mean=0.0, std=0.001)  # start at the first stage's boxes
        nn.init.zeros_(self.reg_branch[-1].bias)

    def proposal_budget(self, training: bool) -> PostProcessConfig:
        """Which first-stage boxes become RoIs, while training or at test (``cfg.proposals``)."""
        return self.cfg.proposals.budget(training)

    def assign_targets(self, proposals: List[Detections], gt_boxes: List[torch.Tensor],
                       gt_labels: List[torch.Tensor]) -> RoiTargets:
        """Sampled RoIs and their targets (``roi_heads.proposal_targets``)."""
        return assign_roi_targets([p.boxes for p in proposals], [p.labels for p in proposals], gt_boxes, gt_labels,
                                  self.cfg)

    def forward(self, features: SparseFeatures, rois: List[torch.Tensor]) -> Dict[str, torch.Tensor]:
        """Args:
            features: the first stage's sparse backbone stages.
            rois: per frame ``(K_i, 7)`` RoIs (the frame the model was fed).

        Returns:
            ``{"cls": (K,) logits, "reg": (K, 3) codes}``, rows of all frames in order.
        """
        boxes = torch.cat(rois).float()
        frame = torch.cat([torch.full((r.shape[0],), i, dtype=torch.int64, device=boxes.device)
                           for i, r in enumerate(rois)])
        points = roi_grid_points(boxes, self.cfg.grid_size)  # (K, G^3, 3)
        pooled = [pool(features.stages[s - 1], points, frame) for s, pool in zip(self.cfg.pool_stages, self.pools)]
        # the width is explicit: a process whose frames have neither a proposal nor a ground-truth
        # box has no RoI, and its empty rows still take part in the shared BatchNorm and losses
        flat = self.shared[0].in_features
        shared = self.shared(torch.cat(pooled, dim=-1).reshape(boxes.shape[0], flat))
        return {"cls": self.cls_branch(shared)[:, 0], "reg": self.reg_branch(shared)}

    def loss(self, outputs: Dict[str, torch.Tensor], targets: RoiTargets) -> Dict[str, torch.Tensor]:
        """``{"loss", "cls_loss", "reg_loss"}``: BCE on the IoU-guided target over all sampled RoIs,
        smooth-L1 on the codes of the regressed ones (normalised by their count), weighted."""
        cls = outputs["cls"]
        n_rois = max(batch_count(cls.shape[0]), 1.0)
        cls_loss = F.binary_cross_entropy_with_logits(cls, targets.cls_target.to(cls.dtype), reduction="sum") / n_rois
        mask = targets.reg_mask
        n_reg = max(batch_count(int(mask.sum())), 1.0)
        diff = outputs["reg"][mask] - targets.reg_target[mask].to(cls.dtype)
        reg_loss = smooth_l1(diff, self.cfg.smooth_l1_beta).sum() / n_reg
        total = self.cfg.cls_weight * cls_loss + self.cfg.reg_weight * reg_loss
        return {"loss": total, "cls_loss": cls_loss.detach(), "reg_loss": reg_loss.detach()}

    def zero_loss(self) -> Dict[str, torch.Tensor]:
        """The loss dict of a step without RoIs to learn from: zeros, the total tied to every
        parameter so that each gets a (zero) gradient, as data-parallel training expects."""
        total = sum(p.sum() for p in self.parameters()) * 0.0
        return {"loss": total, "cls_loss": total.detach(), "reg_loss": total.detach()}

    @torch.no_grad()
    def decode(self, outputs: Dict[str, torch.Tensor], proposals: List[Detections]) -> List[Detections]:
        """Refined boxes per frame: decode, score (sigmoid of the logit), ``cfg.postprocess``."""
        scores_all = torch.sigmoid(outputs["cls"].float())
        boxes_all = decode_edge_boxes(torch.cat([p.boxes for p in proposals]).float(), outputs["reg"].float())
        results, start = [], 0
        for p in proposals:
            end = start + p.boxes.shape[0]
            boxes, scores, labels = boxes_all[start:end], scores_all[start:end], p.labels
            start = end
            kept = select(boxes, scores, labels, self.cfg.postprocess)
            results.append(Detections(boxes=boxes[kept], scores=scores[kept], labels=labels[kept].long()))
        return results
