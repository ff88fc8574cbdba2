"""Config -> detector parts -> detector, in plain code (no registry).

``build_detector`` reads a :class:`~cornerpoint3d.models.config.DetectorConfig` and passes
the parts it makes to :class:`~cornerpoint3d.models.detectors.single_stage.SingleStageDetector`,
and, with a ``roi_head``, that detector and an EdgeHead to
:class:`~cornerpoint3d.models.detectors.two_stage.TwoStageDetector`.
Each part is built from the channels the part before it declares.
"""

from __future__ import annotations

from typing import Dict, List, Sequence, Union

from torch import nn

from cornerpoint3d.errors import ConfigError
from cornerpoint3d.models.backbones.bev_backbone import BEVBackbone
from cornerpoint3d.models.backbones.height_compression import HeightCompression
from cornerpoint3d.models.backbones.sparse_backbone import VoxelResBackbone8x
from cornerpoint3d.models.backbones.vfe import MeanVFE
from cornerpoint3d.models.config import AnchorHeadConfig, DetectorConfig, GridConfig, HeadConfig, HeatmapHeadConfig
from cornerpoint3d.models.dense_heads.anchor_head import AnchorHead
from cornerpoint3d.models.dense_heads.heatmap_head import HeatmapHead
from cornerpoint3d.models.detectors.single_stage import SingleStageDetector
from cornerpoint3d.models.detectors.two_stage import TwoStageDetector
from cornerpoint3d.models.necks.msgm import MSGM
from cornerpoint3d.models.necks.sensor_direction import SensorDirection
from cornerpoint3d.models.roi_heads.edge_head import EdgeHead


def post_centre_range(grid: GridConfig, margin: float) -> List[float]:
    """``(6,)`` box centres a head keeps: the point range grown by ``margin`` metres on every side."""
    pr = grid.point_range
    return [pr[0] - margin, pr[1] - margin, pr[2] - margin, pr[3] + margin, pr[4] + margin, pr[5] + margin]


def build_necks(cfg: DetectorConfig, in_channels: int) -> Dict[str, nn.Module]:
    """The necks between BEV backbone and head, in order: ``msgm`` (if configured), then
    ``sensor_direction`` (if ``head.sensor_direction``: two more head inputs)."""
    necks: Dict[str, nn.Module] = {}
    channels = in_channels
    if cfg.msgm is not None:
        necks["msgm"] = MSGM(channels, cfg.msgm)
        channels = necks["msgm"].out_channels
    if getattr(cfg.head, "sensor_direction", False):
        necks["sensor_direction"] = SensorDirection(channels, cfg.head.corner_origin)
    return necks


def build_dense_head(cfg: HeadConfig, in_channels: int, class_names: Sequence[str], grid: GridConfig) -> nn.Module:
    """The dense head of ``cfg.type`` on ``in_channels`` BEV features."""
    post_range = post_centre_range(grid, cfg.post_centre_margin)
    if isinstance(cfg, HeatmapHeadConfig):
        return HeatmapHead(in_channels, len(class_names), cfg, post_range)
    if isinstance(cfg, AnchorHeadConfig):
        try:
            return AnchorHead(in_channels, class_names, cfg, post_range)
        except ValueError as e:
            raise ConfigError(f"model.head: {e}") from None
    raise ConfigError(f"model.head: no dense head for type {cfg.type!r}")


def build_detector(cfg: DetectorConfig, class_names: Sequence[str],
                   grid: GridConfig) -> Union[SingleStageDetector, TwoStageDetector]:
    """Assemble the detector described by ``cfg`` for ``class_names`` on the voxel ``grid``."""
    first = build_single_stage(cfg.first_stage(), class_names, grid)
    if cfg.roi_head is None:
        return first
    backbone = first.backbone_3d
    roi_head = EdgeHead(cfg.roi_head, backbone.stage_channels, backbone.stage_strides_zyx, grid)
    return TwoStageDetector(first, roi_head, cfg.roi_head.first_stage_precision)


def build_single_stage(cfg: DetectorConfig, class_names: Sequence[str], grid: GridConfig) -> SingleStageDetector:
    """The one-stage detector of ``cfg`` (its ``roi_head`` is not looked at)."""
    if not class_names:
        raise ConfigError("a detector needs at least one class name")
    vfe = MeanVFE(cfg.vfe.num_point_features)
    try:
        backbone_3d = VoxelResBackbone8x(vfe.out_channels, grid.grid_size, cfg.backbone_3d)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    to_bev = HeightCompression(backbone_3d.out_channels, backbone_3d.out_depth)
    bev_backbone = BEVBackbone(to_bev.out_channels, cfg.bev_backbone)
    necks = build_necks(cfg, bev_backbone.out_channels)
    channels = list(necks.values())[-1].out_channels if necks else bev_backbone.out_channels
    head = build_dense_head(cfg.head, channels, class_names, grid)
    detector = SingleStageDetector(vfe, backbone_3d, to_bev, bev_backbone, head, grid, class_names, necks)
    if cfg.head.stride is not None and cfg.head.stride != detector.feature_stride:
        raise ConfigError(f"head.stride is {cfg.head.stride} but the backbones give a feature stride of "
                          f"{detector.feature_stride}")
    return detector
