"""One-stage detectors assembled from named parts chosen by a :class:`DetectorConfig`.

``VFE -> sparse 3D backbone -> height compression -> BEV backbone -> [MSGM] -> dense head``.
CenterPoint and CornerPoint3D are the same class with different configs (head anchor
``center`` vs ``nearest_corner``, MSGM off vs on). No device is hard-coded: move the model
and the batch with ``.to(device)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional

import torch
from torch import nn

from cornerpoint3d.errors import ConfigError
from cornerpoint3d.models.batch import Detections, VoxelBatch
from cornerpoint3d.models.bev_backbone import BEVBackbone
from cornerpoint3d.models.config import DetectorConfig, GridConfig
from cornerpoint3d.models.heads.anchor_coding import BEVMap, make_coder
from cornerpoint3d.models.heads.dense_head import DenseHead
from cornerpoint3d.models.height_compression import HeightCompression
from cornerpoint3d.models.msgm import MSGM
from cornerpoint3d.models.sparse_backbone import SparseFeatures, VoxelResBackbone8x, conv_out_size
from cornerpoint3d.models.vfe import MeanVFE


@dataclass
class DetectorFeatures:
    """Intermediate features, kept for a second (RoI) stage.

    Attributes:
        sparse: the sparse backbone's per-stage tensors.
        bev: ``(B, C, H, W)`` features entering the dense head (after the MSGM if any).
    """

    sparse: SparseFeatures
    bev: torch.Tensor


def feature_map_size(grid: GridConfig, cfg: DetectorConfig) -> tuple[int, int, int]:
    """``(stride, W, H)`` of the head's feature map for ``grid`` (stride in voxels)."""
    nx, ny, _ = grid.grid_size
    w, h = nx, ny
    s4 = cfg.backbone_3d.stage4_stride_xy
    for s in (2, 2, s4):  # stages 2-4: kernel 3, padding 1 in x and y
        w, h = conv_out_size(w, 3, s, 1), conv_out_size(h, 3, s, 1)
    bev = cfg.bev_backbone
    s0, u0 = bev.layer_strides[0], bev.upsample_strides[0]
    w, h = conv_out_size(w, 3, s0, 1) * u0, conv_out_size(h, 3, s0, 1) * u0
    stride = cfg.backbone_3d.stride * bev.downsample
    if abs(stride - round(stride)) > 1e-9 or stride < 1:
        raise ConfigError(f"the BEV backbone gives a feature stride of {stride} voxels; it must be an integer")
    return int(round(stride)), w, h


class Detector(nn.Module):
    """A CenterPoint-style one-stage detector (see the module doc).

    Attributes:
        cfg, class_names, grid: what it was built from (stored so checkpoints can rebuild it).
    """

    def __init__(self, cfg: DetectorConfig, class_names: List[str], grid: GridConfig):
        super().__init__()
        if not class_names:
            raise ConfigError("a detector needs at least one class name")
        self.cfg, self.class_names, self.grid = cfg, list(class_names), grid
        self.vfe = MeanVFE(cfg.vfe.num_point_features)
        try:
            self.backbone_3d = VoxelResBackbone8x(self.vfe.out_channels, grid.grid_size, cfg.backbone_3d)
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.height_compression = HeightCompression(self.backbone_3d.out_channels, self.backbone_3d.out_depth)
        self.bev_backbone = BEVBackbone(self.height_compression.out_channels, cfg.bev_backbone)
        channels = self.bev_backbone.out_channels
        self.msgm: Optional[MSGM] = None
        if cfg.msgm is not None:
            self.msgm = MSGM(channels, cfg.msgm)
            channels = self.msgm.out_channels
        stride, width, height = feature_map_size(grid, cfg)
        if cfg.head.stride is not None and cfg.head.stride != stride:
            raise ConfigError(f"head.stride is {cfg.head.stride} but the backbones give a feature stride of {stride}")
        self.feature_stride = stride
        pr, vs = grid.point_range, grid.voxel_size
        bev_map = BEVMap(pr[0], pr[1], vs[0] * stride, vs[1] * stride, width, height)
        coder = make_coder(cfg.head.anchor, bev_map, cfg.head.corner_origin, cfg.head.yaw_from_vector or 0.0,
                           nearest_only=cfg.head.candidates == "nearest_only")
        m = cfg.head.post_center_margin
        post_range = [pr[0] - m, pr[1] - m, pr[2] - m, pr[3] + m, pr[4] + m, pr[5] + m]
        self.dense_head = DenseHead(channels, len(self.class_names), coder, cfg.head, post_range)
        self._dense_parts_channels_last()

    def _dense_parts_channels_last(self) -> None:
        """Hold the 2D convolutions' weights channels-last, so that the BEV features are too.

        PyTorch's CPU (oneDNN) convolutions run 12-20 % faster forward + backward on the
        CPU recipes' 80 x 80 BEV maps in this layout (one frame, one thread: BEV backbone,
        MSGM and head 61 -> 52 ms for CenterPoint, 124 -> 104 ms for CornerPoint3D); the
        values are the same up to float rounding order, the state dict is unchanged.
        """
        for part in (self.bev_backbone, self.msgm, self.dense_head):
            if part is not None:
                part.to(memory_format=torch.channels_last)

    def extract(self, batch: VoxelBatch) -> DetectorFeatures:
        """Run everything up to (not including) the dense head (needs at least one voxel in the batch)."""
        if batch.coords.shape[0] == 0:
            raise ValueError("the batch has no voxels (no points inside the point range)")
        voxel_features = self.vfe(batch.voxels, batch.num_points)
        sparse = self.backbone_3d(voxel_features, batch.coords, batch.batch_size)
        bev = self.bev_backbone(self.height_compression(sparse.out))
        if self.msgm is not None:
            bev = self.msgm(bev)
        bm = self.dense_head.coder.bev_map
        if bev.shape[-2:] != (bm.height, bm.width):
            raise RuntimeError(f"feature map {tuple(bev.shape[-2:])} differs from the head's ({bm.height}, {bm.width})")
        return DetectorFeatures(sparse=sparse, bev=bev)

    def losses(self, batch: VoxelBatch) -> Dict[str, torch.Tensor]:
        """``{"loss": total, "hm_loss", "loc_loss"}`` for a batch with ground truth (any mode)."""
        if len(batch.gt_boxes) != batch.batch_size or len(batch.gt_labels) != batch.batch_size:
            raise ValueError("training needs gt_boxes and gt_labels for every frame of the batch")
        outputs = self.dense_head(self.extract(batch).bev)
        return self.dense_head.loss(outputs, batch.gt_boxes, batch.gt_labels)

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
        return self.dense_head.decode(self.dense_head(self.extract(batch).bev))


def build_detector(cfg: DetectorConfig, class_names: List[str], grid: GridConfig) -> Detector:
    """Assemble the detector described by ``cfg`` for ``class_names`` on the voxel ``grid``."""
    return Detector(cfg, class_names, grid)
