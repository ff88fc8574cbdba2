"""Assembled detectors: config loading, forward/backward/predict, and overfitting a few synthetic frames."""

from __future__ import annotations

import math
import time
from typing import List

import numpy as np
import pytest
import torch

from cornerpoint3d.config_schema import from_dict, to_dict
from cornerpoint3d.data.voxelize import batch_coords, voxelize
from cornerpoint3d.errors import ConfigError
from cornerpoint3d.geometry.iou import bev_iou
from cornerpoint3d.models.batch import Detections, VoxelBatch
from cornerpoint3d.models.batchnorm import recalibrate_batchnorm
from cornerpoint3d.models.config import (BackboneConfig, BEVBackboneConfig, DetectorConfig, GridConfig,
                                         HeatmapHeadConfig, MSGMConfig, PostProcessConfig)
from cornerpoint3d.models.build import build_detector

#: the head type of each detector name in these tests
HEAD_TYPE = {"centerpoint": "centre_heatmap", "cornerpoint3d": "corner_heatmap"}
GRID = GridConfig(point_range=(0.0, -12.8, -3.0, 25.6, 12.8, 1.0), voxel_size=(0.2, 0.2, 0.25))


def tiny_config(name: str, msgm: bool) -> DetectorConfig:
    return DetectorConfig(
        name=name,
        backbone_3d=BackboneConfig(channels=(8, 16, 16, 32), blocks_per_stage=(1, 1, 1, 1), out_channels=32,
                                   stage4_padding_z=1),
        bev_backbone=BEVBackboneConfig(layer_nums=[2], layer_strides=[1], num_filters=[32],
                                       upsample_strides=[2], num_upsample_filters=[32]),
        msgm=MSGMConfig() if msgm else None,
        head=HeatmapHeadConfig(type=HEAD_TYPE[name], head_channels=32,
                               postprocess=PostProcessConfig(score_threshold=0.1, iou_threshold=0.1)),
    )


def surface_points(box: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, 3)`` points uniformly on the four side faces and the top of ``box`` (LiDAR frame)."""
    x, y, z, l, w, h, yaw = box
    face = rng.integers(0, 5, n)
    u, v = rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)
    local = np.zeros((n, 3))
    local[:, 0] = np.select([face == 0, face == 1], [0.5 * l, -0.5 * l], u * l)
    local[:, 1] = np.select([face == 2, face == 3], [0.5 * w, -0.5 * w], np.where(face < 2, u * w, v * w))
    local[:, 2] = np.where(face == 4, 0.5 * h, v * h)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.column_stack([local[:, 0] * c - local[:, 1] * s + x, local[:, 0] * s + local[:, 1] * c + y,
                            local[:, 2] + z])


def synthetic_frame(rng: np.random.Generator, n_boxes: int = 3):
    """Points ``(P, 4)`` of a ground plane and ``n_boxes`` non-overlapping cars, and their boxes ``(M, 7)``."""
    boxes: List[np.ndarray] = []
    while len(boxes) < n_boxes:
        b = np.array([rng.uniform(4, 22), rng.uniform(-9, 9), -2.2, rng.uniform(3.6, 4.6),
                      rng.uniform(1.6, 2.0), 1.6, rng.uniform(-math.pi, math.pi)])
        if all(np.hypot(*(b[:2] - o[:2])) > 6.0 for o in boxes):
            boxes.append(b)
    pr = GRID.point_range
    ground = np.column_stack([rng.uniform(pr[0], pr[3], 3000), rng.uniform(pr[1], pr[4], 3000),
                              np.full(3000, -3.0 + 0.01)])
    pts = np.concatenate([ground] + [surface_points(b, 800, rng) for b in boxes])
    pts = np.column_stack([pts, rng.uniform(0, 1, len(pts))]).astype(np.float32)
    return pts, np.stack(boxes).astype(np.float32)


def make_batch(frames) -> VoxelBatch:
    vox = [voxelize(p, GRID.voxel_size, GRID.point_range, 5, 20000) for p, _ in frames]
    v, n, c = batch_coords(vox)
    return VoxelBatch(voxels=torch.from_numpy(v), num_points=torch.from_numpy(n), coords=torch.from_numpy(c),
                      batch_size=len(frames), gt_boxes=[torch.from_numpy(b) for _, b in frames],
                      gt_labels=[torch.zeros(len(b), dtype=torch.int64) for _, b in frames],
                      frame_ids=[f"{i:06d}" for i in range(len(frames))])


def test_config_from_dict_round_trip_and_head_type():
    cfg = from_dict(DetectorConfig, {"name": "cornerpoint3d", "msgm": {},
                                     "head": {"type": "corner_heatmap", "max_objects": 100}})
    assert cfg.head.keypoint == "corner" and cfg.msgm is not None and cfg.head.max_objects == 100
    again = from_dict(DetectorConfig, to_dict(cfg))
    assert again == cfg
    ablation = from_dict(DetectorConfig, {"name": "centerpoint", "head": {"type": "corner_heatmap"}})
    assert ablation.head.keypoint == "corner" and ablation.head.peak_kernel == 3  # the type decides, not the name
    with pytest.raises(ConfigError, match="missing required key 'head'"):
        from_dict(DetectorConfig, {"name": "cornerpoint3d"})
    with pytest.raises(ConfigError, match="'head' needs a 'type:'"):
        from_dict(DetectorConfig, {"name": "cornerpoint3d", "head": {}})  # fits both heatmap types
    with pytest.raises(ConfigError, match="unknown key 'head.anchor'"):
        from_dict(DetectorConfig, {"head": {"type": "centre_heatmap", "anchor": "center"}})  # the old key
    grid = from_dict(GridConfig, {"point_range": [0, -40, -3, 70.4, 40, 1], "voxel_size": [0.05, 0.05, 0.1]})
    assert grid.grid_size == (1408, 1600, 40)


@pytest.mark.parametrize("bad, key", [
    ({"head": {"gaussian_overlap": 1.5}}, "'head'"),
    ({"backbone_3d": {"channels": [16, 32, 64]}}, "backbone_3d"),
    ({"bev_backbone": {"layer_nums": [5, 5], "layer_strides": [1], "num_filters": [1], "upsample_strides": [1],
                       "num_upsample_filters": [1]}}, "bev_backbone"),
    ({"msgm": {"kernel_sizes": [1, 2]}}, "msgm"),
    ({"head": {"type": "corner_heatmap", "code_weights": [1.0] * 8}}, "'head': code_weights"),
    ({"name": "pointpillars"}, "name"),
    ({"head": {"type": "centre_heatmap", "nms_iou": 0.1}}, "head.nms_iou"),
    ({"head": {"nms_iou": 0.1}}, "unknown key 'head.nms_iou'"),  # no type, and a key no type has
])
def test_config_errors_name_the_key(bad, key):
    with pytest.raises(ConfigError, match=key):
        from_dict(DetectorConfig, {"head": {"type": "centre_heatmap"}, **bad})


def test_stride_4_backbone_gives_the_same_head_map_with_less_upsampling():
    cfg = tiny_config("cornerpoint3d", True)
    cfg.backbone_3d = BackboneConfig(channels=(8, 16, 16, 32), blocks_per_stage=(1, 1, 1, 1), out_channels=32,
                                     stage4_padding_z=1, stage4_stride_xy=1)
    cfg.bev_backbone = BEVBackboneConfig(layer_nums=[2], layer_strides=[1], num_filters=[32],
                                         upsample_strides=[1], num_upsample_filters=[32])
    cfg.head.sensor_direction = True
    model = build_detector(cfg, ["Car"], GRID)
    assert model.feature_stride == 4
    rng = np.random.default_rng(0)
    batch = make_batch([synthetic_frame(rng), synthetic_frame(rng, 1)])
    out = model.dense_head(model.extract(batch).bev)
    assert out["heatmap"].shape[-2:] == (128 // 4, 128 // 4)
    losses = model(batch)
    losses["loss"].backward()
    assert all(p.grad is not None for p in model.parameters())


def test_build_rejects_inconsistent_stride_and_flat_grid():
    with pytest.raises(ConfigError, match="head.stride"):
        build_detector(DetectorConfig(backbone_3d=BackboneConfig(stage4_padding_z=1),
                                      head=HeatmapHeadConfig(type="centre_heatmap", stride=4)), ["Car"], GRID)
    with pytest.raises(ConfigError, match="z"):  # 16 z voxels and no stage-4 z padding
        build_detector(DetectorConfig(head=HeatmapHeadConfig(type="centre_heatmap")), ["Car"], GRID)


@pytest.mark.parametrize("name, msgm", [("centerpoint", False), ("cornerpoint3d", True)])
def test_forward_backward_predict(name, msgm):
    torch.manual_seed(0)
    model = build_detector(tiny_config(name, msgm), ["Car", "Pedestrian"], GRID)
    assert model.feature_stride == 4
    rng = np.random.default_rng(0)
    batch = make_batch([synthetic_frame(rng), synthetic_frame(rng, 1)])
    batch.gt_labels[0][1] = 1
    model.train()
    losses = model(batch)
    assert set(losses) == {"loss", "hm_loss", "loc_loss"} and torch.isfinite(losses["loss"])
    losses["loss"].backward()
    no_grad = [n for n, p in model.named_parameters() if p.grad is None]
    assert not no_grad
    model.eval()
    dets = model.predict(batch)
    assert len(dets) == 2 and all(isinstance(d, Detections) for d in dets)
    assert all(d.boxes.shape[1] == 7 and d.scores.shape == d.labels.shape == d.boxes.shape[:1] for d in dets)
    assert isinstance(model(batch), list)  # eval-mode forward predicts
    empty = make_batch([synthetic_frame(rng)])
    empty.gt_boxes, empty.gt_labels = [], []
    with pytest.raises(ValueError, match="gt_boxes"):
        model.losses(empty)
    nothing = VoxelBatch(torch.zeros(0, 5, 4), torch.zeros(0, dtype=torch.int32), torch.zeros(0, 4, dtype=torch.int32),
                         2, [torch.zeros(0, 7)] * 2, [torch.zeros(0, dtype=torch.int64)] * 2)
    assert [len(d.boxes) for d in model.predict(nothing)] == [0, 0]
    with pytest.raises(ValueError, match="no voxels"):
        model.losses(nothing)


def _matched(dets: Detections, gt: torch.Tensor, iou_min: float) -> int:
    if len(dets.boxes) == 0:
        return 0
    iou = bev_iou(gt[:, [0, 1, 3, 4, 6]].double().numpy(), dets.boxes[:, [0, 1, 3, 4, 6]].double().numpy(),
                  frame="lidar")
    return int((iou.max(axis=1) >= iou_min).sum())


@pytest.mark.slow  # about 20 s per variant on one core
@pytest.mark.parametrize("name, msgm", [("centerpoint", False), ("cornerpoint3d", True)])
def test_tiny_model_overfits_synthetic_frames(name, msgm):
    torch.manual_seed(0)
    torch.set_num_threads(1)
    rng = np.random.default_rng(1)
    frames = [synthetic_frame(rng) for _ in range(2)]
    batch = make_batch(frames)
    model = build_detector(tiny_config(name, msgm), ["Car"], GRID)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
    start = time.time()
    model.train()
    for _ in range(150):
        losses = model(batch)
        opt.zero_grad()
        losses["loss"].backward()
        opt.step()
    # BN momentum 0.01: after 150 steps the running stats lag; re-estimate them on the training batch
    assert recalibrate_batchnorm(model, [batch], lambda m, b: m.dense_head(m.extract(b).bev)) == 1
    model.eval()
    dets = model.predict(batch)
    print(f"{name}: {time.time() - start:.1f}s, final loss {losses['loss'].item():.3f}")
    for d, gt in zip(dets, batch.gt_boxes):
        confident = Detections(d.boxes[d.scores > 0.3], d.scores[d.scores > 0.3], d.labels[d.scores > 0.3])
        assert _matched(confident, gt, 0.7) == len(gt), (confident.boxes, gt)
        assert len(confident.boxes) == len(gt)  # no confident false positives


def test_parts_declare_channels_and_stride_and_the_detector_owns_the_bev_grid():
    from cornerpoint3d.models.bev_grid import BEVGrid
    from cornerpoint3d.models.detectors.single_stage import SingleStageDetector

    cfg = tiny_config("cornerpoint3d", True)
    cfg.head.sensor_direction = True
    model = build_detector(cfg, ["Car"], GRID)
    assert model.backbone_3d.out_shape == (1, 16, 16) and model.backbone_3d.stride == 8
    assert model.bev_backbone.output_size(16, 16) == (32, 32) and model.bev_backbone.stride == 0.5
    assert model.neck_names == ["msgm", "sensor_direction"]
    assert model.msgm.out_channels == 32 and model.sensor_direction.out_channels == model.dense_head.in_channels == 34
    assert model.bev_grid == BEVGrid(0.0, -12.8, 0.8, 0.8, 32, 32) and model.feature_stride == 4
    assert not hasattr(model.dense_head.coder, "bev_map")  # the grid is handed in, not read out of a coder
    rng = np.random.default_rng(0)
    assert model.extract(make_batch([synthetic_frame(rng)])).bev.shape == (1, 34, 32, 32)
    parts = dict(vfe=model.vfe, backbone_3d=model.backbone_3d, to_bev=model.height_compression,
                 bev_backbone=model.bev_backbone, dense_head=model.dense_head, voxel_grid=GRID, class_names=["Car"])
    with pytest.raises(ConfigError, match="takes 34 channels, the parts before it give 32"):
        SingleStageDetector(**parts, necks={"msgm": model.msgm})
