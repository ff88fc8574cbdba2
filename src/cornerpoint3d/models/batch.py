"""What a detector eats and what it returns (torch tensors).

The engine builds a :class:`VoxelBatch` from :class:`~cornerpoint3d.data.sample.FrameSample`
objects (voxelized by ``cornerpoint3d.data.voxelize``); a detector returns one
:class:`Detections` per frame. Boxes are always ``(x, y, z, l, w, h, yaw)`` in the
frame the model was fed (LiDAR frame after the data-integration z-shift).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List

import torch


@dataclass
class VoxelBatch:
    """A batch of voxelized frames.

    Attributes:
        voxels: ``(V, T, F)`` float32, up to T points per voxel (zero padded), F point features.
        num_points: ``(V,)`` int32, real points in each voxel (>= 1).
        coords: ``(V, 4)`` int32 ``(batch_index, z, y, x)`` voxel indices (spconv order).
        batch_size: number of frames.
        gt_boxes: per frame ``(M_i, 7)`` float32 ground-truth boxes (empty at inference).
        gt_labels: per frame ``(M_i,)`` int64 class indices into the model's class names.
        frame_ids: per frame name.
    """

    voxels: torch.Tensor
    num_points: torch.Tensor
    coords: torch.Tensor
    batch_size: int
    gt_boxes: List[torch.Tensor] = field(default_factory=list)
    gt_labels: List[torch.Tensor] = field(default_factory=list)
    frame_ids: List[str] = field(default_factory=list)

    def to(self, device: torch.device | str) -> "VoxelBatch":
        return VoxelBatch(
            voxels=self.voxels.to(device, non_blocking=True),
            num_points=self.num_points.to(device, non_blocking=True),
            coords=self.coords.to(device, non_blocking=True),
            batch_size=self.batch_size,
            gt_boxes=[b.to(device) for b in self.gt_boxes],
            gt_labels=[l.to(device) for l in self.gt_labels],
            frame_ids=list(self.frame_ids),
        )


@dataclass
class Detections:
    """Detections of one frame.

    Attributes:
        boxes: ``(K, 7)`` float32 boxes ``(x, y, z, l, w, h, yaw)``.
        scores: ``(K,)`` float32 in [0, 1].
        labels: ``(K,)`` int64 class indices.
    """

    boxes: torch.Tensor
    scores: torch.Tensor
    labels: torch.Tensor

    def to(self, device: torch.device | str) -> "Detections":
        return Detections(self.boxes.to(device), self.scores.to(device), self.labels.to(device))
