"""A two-stage detector: a one-stage detector proposes boxes, a RoI head refines them.

Composed of the parts it is given: ``first_stage`` (a
:class:`~cornerpoint3d.models.detectors.single_stage.SingleStageDetector`) and ``roi_head``.
The RoI head (EdgeHead later) sees the first stage's features (its per-stage sparse tensors
and BEV map), the proposals and the detector's BEV grid, and implements:

- ``forward(features, proposals, grid) -> outputs`` (a dict of tensors);
- ``loss(outputs, proposals, gt_boxes, gt_labels) -> {"loss": total, ...}``;
- ``decode(outputs, proposals) -> List[Detections]``.
"""

from __future__ import annotations

from typing import Dict, List

import torch
from torch import nn

from cornerpoint3d.models.batch import Detections, VoxelBatch
from cornerpoint3d.models.detectors.single_stage import SingleStageDetector, require_ground_truth


class TwoStageDetector(nn.Module):
    """Args:
        first_stage: proposes boxes (its dense head's decoding, without gradient).
        roi_head: refines them (see the module doc).

    Attributes:
        bev_grid, class_names, grid: the first stage's.
    """

    def __init__(self, first_stage: SingleStageDetector, roi_head: nn.Module):
        super().__init__()
        self.first_stage, self.roi_head = first_stage, roi_head
        self.bev_grid, self.class_names, self.grid = first_stage.bev_grid, first_stage.class_names, first_stage.grid

    def losses(self, batch: VoxelBatch) -> Dict[str, torch.Tensor]:
        """The first stage's losses plus the RoI head's (prefixed ``roi_``), summed under ``"loss"``."""
        first = self.first_stage
        require_ground_truth(batch)
        features = first.extract(batch)
        dense = first.dense_head(features.bev)
        out = first.dense_head.loss(dense, batch.gt_boxes, batch.gt_labels, self.bev_grid)
        proposals = first.dense_head.decode({k: v.detach() for k, v in dense.items()}, self.bev_grid)
        roi = self.roi_head.loss(self.roi_head(features, proposals, self.bev_grid), proposals,
                                 batch.gt_boxes, batch.gt_labels)
        total = out["loss"] + roi["loss"]
        return {**out, **{f"roi_{k}": v for k, v in roi.items()}, "loss": total}

    def forward(self, batch: VoxelBatch):
        """Train mode: the loss dict (total under ``"loss"``). Eval mode: :meth:`predict`."""
        if self.training:
            return self.losses(batch)
        return self.predict(batch)

    @torch.no_grad()
    def predict(self, batch: VoxelBatch) -> List[Detections]:
        """The refined proposals, one :class:`Detections` per frame (no voxel: the first stage's empty result)."""
        first = self.first_stage
        if batch.coords.shape[0] == 0:
            return first.predict(batch)
        features = first.extract(batch)
        proposals = first.dense_head.decode(first.dense_head(features.bev), self.bev_grid)
        return self.roi_head.decode(self.roi_head(features, proposals, self.bev_grid), proposals)
