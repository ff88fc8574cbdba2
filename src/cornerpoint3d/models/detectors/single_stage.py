"""A one-stage detector composed of the parts it is given (as torchvision's GeneralizedRCNN).

``VFE -> sparse 3D backbone -> to-BEV -> BEV backbone -> [necks] -> dense head``.
CenterPoint and CornerPoint3D are the same class with different parts (``models.build``
maps a config to them). Each part declares its ``out_channels`` and ``stride``; the detector
derives its BEV grid from them once and hands it to the necks and the head. No device is
hard-coded: move the model and the batch with ``.to(device)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import torch
from torch import nn

from cornerpoint3d.errors import ConfigError
from cornerpoint3d.models.backbones.sparse_backbone import SparseFeatures
from cornerpoint3d.models.batch import Detections, VoxelBatch
from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.config import GridConfig


@dataclass
class DetectorFeatures:
    """Intermediate features, kept for a second (RoI) stage.

    Attributes:
        sparse: the sparse backbone's per-stage tensors.
        bev: ``(B, C, H, W)`` features entering the dense head (after the necks), on the detector's BEV grid.
    """

    sparse: SparseFeatures
    bev: torch.Tensor


def bev_grid_of(voxel_grid: GridConfig, backbone_3d: nn.Module, bev_backbone: nn.Module) -> Tuple[int, BEVGrid]:
    """``(stride in voxels, BEV grid)`` of the features the two backbones give on ``voxel_grid``,
    from what they declare (``backbone_3d.stride``, ``.out_shape``; ``bev_backbone.stride``, ``.output_size``)."""
    stride = backbone_3d.stride * bev_backbone.stride
    if abs(stride - round(stride)) > 1e-9 or stride < 1:
        raise ConfigError(f"the BEV backbone gives a feature stride of {stride} voxels; it must be an integer")
    stride = int(round(stride))
    height, width = bev_backbone.output_size(*backbone_3d.out_shape[1:])
    pr, vs = voxel_grid.point_range, voxel_grid.voxel_size
    return stride, BEVGrid(pr[0], pr[1], vs[0] * stride, vs[1] * stride, width, height)


def require_ground_truth(batch: VoxelBatch) -> None:
    """Training needs ``gt_boxes`` and ``gt_labels`` for every frame of ``batch`` (a ValueError otherwise)."""
    if len(batch.gt_boxes) != batch.batch_size or len(batch.gt_labels) != batch.batch_size:
        raise ValueError("training needs gt_boxes and gt_labels for every frame of the batch")


class SingleStageDetector(nn.Module):
    """Points (voxels) -> boxes through the parts passed in (see the module doc).

    Args:
        vfe: voxel feature encoder, ``(V, T, F)`` points -> ``(V, C)``.
        backbone_3d: sparse 3D backbone, voxels -> :class:`SparseFeatures`.
        to_bev: sparse output -> ``(B, C, H, W)`` dense BEV map.
        bev_backbone: 2D backbone over the BEV map.
        dense_head: ``forward(bev)``, ``loss(outputs, gt_boxes, gt_labels, grid)``, ``decode(outputs, grid)``.
        voxel_grid: the voxel grid the points are quantised on.
        class_names: the head's classes, in label order.
        necks: applied in order between the BEV backbone and the head, ``neck(bev, grid)``; each is
            registered under its name (so ``msgm`` keeps its state-dict keys), and keeps the resolution.

    Attributes:
        bev_grid: the :class:`BEVGrid` of the head's features; feature_stride: its stride in voxels.
    """

    def __init__(self, vfe: nn.Module, backbone_3d: nn.Module, to_bev: nn.Module, bev_backbone: nn.Module,
                 dense_head: nn.Module, voxel_grid: GridConfig, class_names: Sequence[str],
                 necks: Optional[Mapping[str, nn.Module]] = None):
        super().__init__()
        if not class_names:
            raise ConfigError("a detector needs at least one class name")
        self.class_names, self.grid = list(class_names), voxel_grid
        self.vfe, self.backbone_3d, self.height_compression, self.bev_backbone = vfe, backbone_3d, to_bev, bev_backbone
        self.neck_names: List[str] = []
        channels = bev_backbone.out_channels
        for name, neck in (necks or {}).items():
            if neck.stride != 1:
                raise ConfigError(f"neck {name!r} has stride {neck.stride}; necks must keep the BEV resolution")
            self.add_module(name, neck)
            self.neck_names.append(name)
            channels = neck.out_channels
        if getattr(dense_head, "in_channels", channels) != channels:
            raise ConfigError(f"the dense head takes {dense_head.in_channels} channels, "
                              f"the parts before it give {channels}")
        self.dense_head = dense_head
        self.feature_stride, self.bev_grid = bev_grid_of(voxel_grid, backbone_3d, bev_backbone)
        self._dense_parts_channels_last()

    def _dense_parts_channels_last(self) -> None:
        """Hold the 2D convolutions' weights channels-last, so that the BEV features are too.

        PyTorch's CPU (oneDNN) convolutions run 12-20 % faster forward + backward on the
        CPU recipes' 80 x 80 BEV maps in this layout (one frame, one thread: BEV backbone,
        MSGM and head 61 -> 52 ms for CenterPoint, 124 -> 104 ms for CornerPoint3D); the
        values are the same up to float rounding order, the state dict is unchanged.
        """
        for part in (self.bev_backbone, *(getattr(self, n) for n in self.neck_names), self.dense_head):
            part.to(memory_format=torch.channels_last)

    def extract(self, batch: VoxelBatch) -> DetectorFeatures:
        """Run everything up to (not including) the dense head (needs at least one voxel in the batch)."""
        sparse = self.sparse_features(batch)
        return DetectorFeatures(sparse=sparse, bev=self.bev_features(sparse))

    def sparse_features(self, batch: VoxelBatch) -> SparseFeatures:
        """The 3D part of :meth:`extract`: VFE and sparse backbone (needs at least one voxel)."""
        if batch.coords.shape[0] == 0:
            raise ValueError("the batch has no voxels (no points inside the point range)")
        voxel_features = self.vfe(batch.voxels, batch.num_points)
        return self.backbone_3d(voxel_features, batch.coords, batch.batch_size)

    def bev_features(self, sparse: SparseFeatures) -> torch.Tensor:
        """The 2D part of :meth:`extract`: the sparse output as a BEV map, the BEV backbone and the
        necks, ``(B, C, H, W)`` on :attr:`bev_grid`."""
        bev = self.bev_backbone(self.height_compression(sparse.out))
        for name in self.neck_names:
            bev = getattr(self, name)(bev, self.bev_grid)
        g = self.bev_grid
        if bev.shape[-2:] != (g.height, g.width):
            raise RuntimeError(f"feature map {tuple(bev.shape[-2:])} differs from the BEV grid's "
                               f"({g.height}, {g.width})")
        return bev

    def losses(self, batch: VoxelBatch) -> Dict[str, torch.Tensor]:
        """``{"loss": total, ...}`` (the head's terms) for a batch with ground truth (any mode)."""
        require_ground_truth(batch)
        outputs = self.dense_head(self.extract(batch).bev)
        return self.dense_head.loss(outputs, batch.gt_boxes, batch.gt_labels, self.bev_grid)

    def forward(self, batch: VoxelBatch):
        """Train mode: the loss dict (total under ``"loss"``). Eval mode: :meth:`predict`."""
        if self.training:
            return self.losses(batch)
        return self.predict(batch)

    @torch.no_grad()
    def predict(self, batch: VoxelBatch) -> List[Detections]:
        """One :class:`Detections` per frame (boxes in the frame the model was fed). Call in eval mode.

        A batch without any voxel (no point inside the range) gives no detections.
        """
        if batch.coords.shape[0] == 0:
            dev = batch.voxels.device
            return [Detections(torch.zeros((0, 7), device=dev), torch.zeros(0, device=dev),
                               torch.zeros(0, dtype=torch.int64, device=dev)) for _ in range(batch.batch_size)]
        return self.predict_from(*self.maps(batch))

    def maps(self, batch: VoxelBatch) -> Tuple[DetectorFeatures, Dict[str, torch.Tensor]]:
        """``(features, the dense head's raw output maps)`` of a batch with at least one voxel: the
        part of :meth:`predict` that a second stage built on this detector computes too
        (:mod:`cornerpoint3d.models.detectors.shared_first_stage`)."""
        features = self.extract(batch)
        return features, self.dense_head(features.bev)

    def predict_from(self, features: DetectorFeatures, outputs: Dict[str, torch.Tensor]) -> List[Detections]:
        """The detections of :meth:`maps`' output (not changed: other detectors may decode it too)."""
        return self.dense_head.decode(outputs, self.bev_grid)
