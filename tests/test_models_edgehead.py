"""EdgeHead and the two-stage detector: codes, RoI grid, voxel pooling, sampling, freezing, training."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from cornerpoint3d.geometry.boxes import corners_bev
from cornerpoint3d.geometry.boxes import nearest_corner as np_nearest_corner
from cornerpoint3d.models.batch import Detections
from cornerpoint3d.models.config import EdgeHeadConfig, PostProcessConfig
from cornerpoint3d.models.build import build_detector
from cornerpoint3d.models.ops.fused_sparse_conv import MIN_BFLOAT16_CHANNELS, bfloat16_products_available
from cornerpoint3d.models.ops.roi_grid import roi_grid_points
from cornerpoint3d.models.ops.sampler import sample_rois
from cornerpoint3d.models.roi_heads.edge_coding import decode_edge_boxes, encode_edge_targets, fold_half_turn
from cornerpoint3d.models.roi_heads.proposal_targets import iou_guided_target
from cornerpoint3d.models.roi_heads.voxel_pool import NEIGHBOUR_OFFSETS, SparseVoxelLookup, VoxelGridPool

from test_models_detector import GRID, make_batch, synthetic_frame, tiny_config


def _random_boxes(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    u = torch.rand((n, 7), generator=g, dtype=torch.float64)
    return torch.stack([u[:, 0] * 60 - 30, u[:, 1] * 60 - 30, u[:, 2] - 1, 3 + 2 * u[:, 3], 1.5 + u[:, 4],
                        1.4 + u[:, 5], (u[:, 6] * 2 - 1) * math.pi], dim=1)


def test_closest_vertex_codes_put_the_nearest_corner_on_the_ground_truth():
    gt = _random_boxes(200, 0)
    rois = gt.clone()
    noise = _random_boxes(200, 1)
    rois[:, :2] += (noise[:, :2] / 30) * 0.8  # up to +-0.8 m
    rois[:, 3:6] *= 0.85 + 0.3 * (noise[:, 3:6] - noise[:, 3:6].min(0).values) / noise[:, 3:6].max()
    rois[:, 6] += noise[:, 6] / math.pi * 0.6 + torch.where(noise[:, 0] > 0, math.pi, 0.0)  # some flipped
    codes = encode_edge_targets(rois, gt, "closest_vertex")
    assert codes[:, 2].abs().max() <= math.pi / 2 + 1e-9
    boxes = decode_edge_boxes(rois, codes)
    # z, l, w, h stay the RoI's; a corner (the RoI's nearest, turned and moved) lands on the ground
    # truth's nearest corner, and it is the decoded box's nearest one unless the move changed which is
    assert torch.equal(boxes[:, 2:6], rois[:, 2:6])
    target = np_nearest_corner(gt.numpy())
    gap = np.linalg.norm(corners_bev(boxes.numpy()) - target[:, None, :], axis=2).min(axis=1)
    np.testing.assert_allclose(gap, 0.0, atol=1e-9)
    same = np.linalg.norm(np_nearest_corner(boxes.numpy()) - target, axis=1) < 1e-9
    assert same.mean() > 0.95
    # the yaw is the ground truth's up to a half turn
    np.testing.assert_allclose(torch.sin(2 * (boxes[:, 6] - gt[:, 6])).numpy(), 0.0, atol=1e-9)
    # the control group (centre) lands the centre instead; (t_x, t_y) are in the RoI frame over its diagonal
    centre = decode_edge_boxes(rois, encode_edge_targets(rois, gt, "centre"))
    torch.testing.assert_close(centre[:, :2], gt[:, :2])
    one = torch.tensor([[10.0, 0.0, 0.0, 4.0, 3.0, 1.5, math.pi / 2]], dtype=torch.float64)
    moved = one.clone()
    moved[0, 1] += 1.0  # 1 m along +y = along the RoI's heading
    torch.testing.assert_close(encode_edge_targets(one, moved, "centre"), torch.tensor([[0.2, 0.0, 0.0]],
                                                                                         dtype=torch.float64))
    with pytest.raises(ValueError, match="target"):
        encode_edge_targets(one, moved, "corner")


def test_fold_half_turn_and_the_iou_guided_target():
    a = torch.linspace(-10, 10, 1001, dtype=torch.float64)
    f = fold_half_turn(a)
    assert f.min() >= -math.pi / 2 - 1e-12 and f.max() <= math.pi / 2 + 1e-12
    np.testing.assert_allclose(torch.sin(2 * (f - a)).numpy(), 0.0, atol=1e-9)
    iou = torch.tensor([0.0, 0.25, 0.5, 0.75, 0.9])
    torch.testing.assert_close(iou_guided_target(iou, 0.25, 0.75), torch.tensor([0.0, 0.0, 0.5, 1.0, 1.0]))


def test_roi_grid_points_fill_the_rotated_box():
    rois = torch.tensor([[5.0, -3.0, 0.5, 4.0, 2.0, 1.5, 0.7]], dtype=torch.float64)
    pts = roi_grid_points(rois, 6)[0]
    assert pts.shape == (216, 3)
    torch.testing.assert_close(pts.mean(0), rois[0, :3])
    d = pts[:, :2] - rois[0, :2]
    c, s = math.cos(0.7), math.sin(0.7)
    along, left = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
    # cell centres: the outermost lie half a cell inside each face
    assert torch.isclose(along.max(), torch.tensor(2.0 - 4.0 / 12, dtype=torch.float64))
    assert torch.isclose(left.max(), torch.tensor(1.0 - 2.0 / 12, dtype=torch.float64))
    assert torch.isclose((pts[:, 2] - 0.5).max(), torch.tensor(0.75 - 1.5 / 12, dtype=torch.float64))


def test_sparse_voxel_lookup_finds_rows_and_nothing_else():
    idx = torch.tensor([[0, 1, 2, 3], [1, 1, 2, 3], [0, 0, 0, 0], [1, 4, 9, 9]])
    look = SparseVoxelLookup(idx, (5, 10, 10))
    q = torch.tensor([[1, 1, 2, 3], [0, 0, 0, 0], [0, 1, 2, 4], [1, 4, 9, 9], [0, -1, 2, 3], [0, 5, 0, 0],
                      [0, 1, 2, 13]])
    assert look.find(q).tolist() == [1, 2, -1, 3, -1, -1, -1]
    assert SparseVoxelLookup(idx[:0], (5, 10, 10)).find(q).tolist() == [-1] * 7


def test_voxel_grid_pool_equals_a_direct_neighbourhood_max():
    torch.manual_seed(0)
    shape = (4, 12, 12)
    all_cells = torch.stack(torch.meshgrid(torch.arange(2), *[torch.arange(s) for s in shape], indexing="ij"),
                            -1).reshape(-1, 4)
    idx = all_cells[torch.randperm(len(all_cells))[:300]]
    stage = SimpleNamespace(features=torch.randn(300, 5, dtype=torch.float64), indices=idx.int(),
                            spatial_shape=list(shape))
    pool = VoxelGridPool(5, 6, (-6.0, -6.0, -2.0, 6.0, 6.0, 2.0), (0.5, 0.5, 0.5), (2, 2, 2)).double().eval()
    with torch.no_grad():
        for m in (pool.feature_norm, pool.out[1]):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    points = (torch.rand((3, 10, 3), dtype=torch.float64) - 0.5) * torch.tensor([14.0, 14.0, 5.0])
    frame = torch.tensor([0, 1, 1])
    got = pool(stage, points, frame)
    # direct: every voxel within one cell (per axis) of the point's cell, the MLP on its features and offset
    cell = pool.cell.double()
    centres = pool.origin.double() + (idx[:, [3, 2, 1]].double() + 0.5) * cell
    point_cell = torch.floor((points - pool.origin.double()) / cell).long()
    voxel_cell = idx[:, [3, 2, 1]]
    expected = torch.zeros(3, 10, 6, dtype=torch.float64)
    feats = pool.feature_norm(pool.feature(stage.features))
    for r in range(3):
        for g in range(10):
            near = (idx[:, 0] == frame[r]) & ((voxel_cell - point_cell[r, g]).abs() <= 1).all(dim=1)
            if near.any():
                values = feats[near] + pool.position(centres[near] - points[r, g])
                expected[r, g] = torch.relu(values.max(dim=0).values)
    expected = pool.out(expected.reshape(-1, 6)).reshape(3, 10, 6)
    torch.testing.assert_close(got, expected)
    assert NEIGHBOUR_OFFSETS.shape == (27, 3)


def test_sampler_splits_hard_and_easy_background():
    iou = torch.cat([torch.full((10,), 0.8), torch.full((50,), 0.3), torch.full((50,), 0.05)])
    s = sample_rois(iou, 40, 0.5, 0.55, 0.55, torch.Generator().manual_seed(0), hard_bg_threshold=0.1,
                    hard_fraction=0.8)
    picked = iou[s.index]
    assert (picked == 0.8).sum() == 10 and (picked == 0.3).sum() == 24 and (picked == 0.05).sum() == 6
    assert s.foreground.sum() == 10 and len(set(s.index.tolist())) == 40
    few_easy = sample_rois(iou[:62], 40, 0.5, 0.55, 0.55, hard_bg_threshold=0.1, hard_fraction=0.8)
    assert (iou[few_easy.index] == 0.05).sum() == 2 and (iou[few_easy.index] == 0.3).sum() == 28


def test_edgehead_config_validates():
    from cornerpoint3d.config_schema import from_dict
    from cornerpoint3d.errors import ConfigError
    from cornerpoint3d.models.config import DetectorConfig

    cfg = from_dict(DetectorConfig, {"head": {"type": "anchor", "anchors": [{"name": "Car", "size": [4, 2, 1.5],
                                                                               "bottom": 0}]},
                                     "roi_head": {"type": "edgehead", "target": "centre"}})
    assert cfg.roi_head.target == "centre" and cfg.first_stage().roi_head is None
    assert cfg.roi_head.proposals.train.post_max == 512 and cfg.roi_head.proposals.post_max == 100
    assert cfg.roi_head.proposals.budget(True).post_max == 512 and cfg.roi_head.proposals.budget(False).train is None
    with pytest.raises(ConfigError, match="roi_head.*pool_stages"):
        from_dict(DetectorConfig, {"head": {"type": "centre_heatmap"}, "roi_head": {"type": "edgehead",
                                                                                      "pool_stages": [2, 5]}})
    with pytest.raises(ConfigError, match="roi_head.*target"):
        from_dict(DetectorConfig, {"head": {"type": "centre_heatmap"}, "roi_head": {"type": "edgehead",
                                                                                      "target": "corner"}})


def two_stage_config(target: str = "closest_vertex"):
    cfg = tiny_config("centerpoint", False)
    cfg.roi_head = EdgeHeadConfig(type="edgehead", target=target, grid_size=4, pool_channels=8, fc_channels=32,
                                  pool_stages=[2, 3, 4], postprocess=PostProcessConfig(iou_threshold=0.1))
    return cfg


def test_two_stage_detector_trains_only_the_roi_head_and_keeps_the_first_stage_bit_identical():
    torch.manual_seed(0)
    model = build_detector(two_stage_config(), ["Car"], GRID)
    assert {k.split(".")[0] for k in model.state_dict()} == {"first_stage", "roi_head"}
    first_state = {k: v.clone() for k, v in model.first_stage.state_dict().items()}
    rng = np.random.default_rng(0)
    batch = make_batch([synthetic_frame(rng), synthetic_frame(rng, 1)])
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=1e-3)
    model.train()
    assert not model.first_stage.training and model.roi_head.training
    for _ in range(3):
        losses = model(batch)
        assert set(losses) == {"loss", "cls_loss", "reg_loss"} and torch.isfinite(losses["loss"])
        opt.zero_grad()
        losses["loss"].backward()
        opt.step()
    assert all(p.grad is None for p in model.first_stage.parameters())
    assert all(p.grad is not None for p in model.roi_head.parameters())
    for k, v in model.first_stage.state_dict().items():  # weights and BatchNorm statistics
        assert torch.equal(v, first_state[k]), k
    model.eval()
    dets = model.predict(batch)
    assert len(dets) == 2 and all(d.boxes.shape[1] == 7 and len(d.scores) == len(d.boxes) for d in dets)
    proposals = model._propose(batch, training=False)[1]
    for d, p in zip(dets, proposals):  # z, l, w, h are the first stage's
        if len(d.boxes):
            match = torch.cdist(d.boxes[:, 3:6].double(), p.boxes[:, 3:6].double()).min(dim=1).values
            assert match.max() < 1e-5


@pytest.mark.parametrize("cars", [0, 1])
def test_a_batch_with_fewer_than_two_rois_trains_with_a_zero_loss(monkeypatch, cars):
    """Frames with at most one car between them and no proposal (sim-kitti has such pairs) give
    fewer than two RoIs, which no BatchNorm can normalise: the step still runs, with a zero loss,
    zero gradients and the BatchNorm statistics kept."""
    torch.manual_seed(0)
    model = build_detector(two_stage_config(), ["Car"], GRID)
    rng = np.random.default_rng(0)
    batch = make_batch([synthetic_frame(rng, 1), synthetic_frame(rng, 1)])
    batch = dataclasses.replace(batch, gt_boxes=[batch.gt_boxes[0][:cars], batch.gt_boxes[1][:0]],
                                gt_labels=[batch.gt_labels[0][:cars], batch.gt_labels[1][:0]])
    propose = model._propose

    def propose_nothing(b, training):
        features, proposals = propose(b, training)
        return features, [Detections(p.boxes[:0], p.scores[:0], p.labels[:0]) for p in proposals]

    monkeypatch.setattr(model, "_propose", propose_nothing)
    for m in model.roi_head.modules():
        if isinstance(m, torch.nn.BatchNorm1d):
            m.running_mean.fill_(0.5)
    model.train()
    losses = model(batch)
    assert float(losses["loss"].detach()) == 0.0
    losses["loss"].backward()
    grads = [p.grad for p in model.roi_head.parameters()]
    assert all(g is not None and not g.any() for g in grads)
    norms = [m for n, m in model.roi_head.named_modules()  # those over RoI rows (not the voxels')
             if isinstance(m, torch.nn.BatchNorm1d) and not n.endswith("feature_norm")]
    assert norms and all(torch.all(m.running_mean == 0.5) and torch.all(m.running_var == 1.0) for m in norms)


def test_two_stage_learns_to_refine_shifted_proposals():
    """The RoI head alone, on proposals that are the ground truth moved by up to 0.5 m: after
    training, the refined boxes' nearest corners are closer to the ground truth's."""
    from cornerpoint3d.models.ops.corners import nearest_corner
    from cornerpoint3d.models.roi_heads.proposal_targets import assign_roi_targets

    torch.manual_seed(0)
    torch.set_num_threads(1)
    cfg = two_stage_config()
    cfg.roi_head.fg_iou, cfg.roi_head.hard_bg_iou = 0.3, 0.1
    model = build_detector(cfg, ["Car"], GRID)
    rng = np.random.default_rng(3)
    batch = make_batch([synthetic_frame(rng) for _ in range(2)])
    gen = torch.Generator().manual_seed(0)

    def shifted(boxes):
        b = boxes.clone()
        b[:, :2] += (torch.rand((len(b), 2), generator=gen) - 0.5)
        b[:, 6] += (torch.rand(len(b), generator=gen) - 0.5) * 0.3
        return b

    features = model.first_stage.extract(batch)
    opt = torch.optim.AdamW(model.roi_head.parameters(), lr=3e-3)
    model.train()
    for _ in range(120):
        rois = [torch.cat([shifted(g) for _ in range(8)]) for g in batch.gt_boxes]
        targets = assign_roi_targets(rois, [torch.zeros(len(r), dtype=torch.int64) for r in rois], batch.gt_boxes,
                                     batch.gt_labels, cfg.roi_head)
        loss = model.roi_head.loss(model.roi_head(features.sparse, targets.rois), targets)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    rois = [shifted(g) for g in batch.gt_boxes]
    with torch.no_grad():
        codes = model.roi_head(features.sparse, rois)["reg"]
    refined = decode_edge_boxes(torch.cat(rois), codes)
    gt = torch.cat(batch.gt_boxes)
    before = (nearest_corner(torch.cat(rois)) - nearest_corner(gt)).norm(dim=1).mean()
    after = (nearest_corner(refined) - nearest_corner(gt)).norm(dim=1).mean()
    assert after < 0.6 * before, (before, after)


def test_the_two_nearest_corners_may_be_different_physical_corners():
    """The RoI's nearest corner (after turning it to the ground truth's yaw) and the ground truth's
    are chosen independently: here the RoI lies further left, so its nearest corner is another one
    of the box's four. The code still moves that corner onto the ground truth's."""
    from cornerpoint3d.models.ops.corners import nearest_corner_index

    gt = torch.tensor([[10.0, 0.5, 0.0, 4.0, 2.0, 1.5, 0.0]], dtype=torch.float64)
    roi = torch.tensor([[10.2, -1.7, 0.0, 4.4, 1.9, 1.5, 0.1]], dtype=torch.float64)
    turned = torch.cat([roi[:, :6], gt[:, 6:]], dim=1)
    assert nearest_corner_index(gt).item() != nearest_corner_index(turned).item()
    box = decode_edge_boxes(roi, encode_edge_targets(roi, gt))
    moved = corners_bev(box.numpy())[0][nearest_corner_index(turned).item()]
    np.testing.assert_allclose(moved, np_nearest_corner(gt.numpy())[0], atol=1e-12)


@pytest.mark.slow  # about 40 s on one core
def test_a_tiny_two_stage_model_overfits_a_few_frames():
    """First stage trained on two frames, then EdgeHead on its proposals through the detector's
    own loss: every car is found, scored confidently, and its nearest corner within 0.25 m."""
    from cornerpoint3d.geometry.iou import bev_iou
    from cornerpoint3d.models.batchnorm import recalibrate_batchnorm

    torch.manual_seed(0)
    torch.set_num_threads(1)
    rng = np.random.default_rng(1)
    batch = make_batch([synthetic_frame(rng) for _ in range(2)])
    model = build_detector(two_stage_config(), ["Car"], GRID)
    first = model.first_stage
    first.train()
    opt = torch.optim.AdamW(first.parameters(), lr=3e-3, weight_decay=0.0)
    for p in first.parameters():
        p.requires_grad_(True)
    for _ in range(150):
        loss = first(batch)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    recalibrate_batchnorm(first, [batch], lambda m, b: m.dense_head(m.extract(b).bev))
    first.requires_grad_(False)
    opt = torch.optim.AdamW(model.roi_head.parameters(), lr=3e-3, weight_decay=0.0)
    model.train()
    assert not model.first_stage.training
    for _ in range(150):
        loss = model(batch)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    recalibrate_batchnorm(model.roi_head, [batch], lambda m, b: model.losses(b))
    model.eval()
    for det, gt in zip(model.predict(batch), batch.gt_boxes):
        confident = det.boxes[det.scores > 0.5]
        assert len(confident) == len(gt)
        iou = bev_iou(gt[:, [0, 1, 3, 4, 6]].double().numpy(), confident[:, [0, 1, 3, 4, 6]].double().numpy(),
                      frame="lidar")
        assert (iou.max(axis=1) >= 0.7).all(), iou
        match = iou.argmax(axis=1)
        gap = np.linalg.norm(np_nearest_corner(confident[match].double().numpy())
                             - np_nearest_corner(gt.double().numpy()), axis=1)
        assert gap.max() < 0.25, gap


def test_the_first_stage_precision_changes_only_the_training_proposals_and_by_bfloat16_rounding():
    """``first_stage_precision: bfloat16`` runs the first stage in bfloat16 while the RoI head
    trains: the sparse features the head pools are float32, the float32 ones bit for bit in the
    layers without bfloat16 products (under 16 channels, or a CPU without AMX) and within
    bfloat16 rounding in the others; the dense head's outputs are within bfloat16 rounding, and
    test time is float32 (the same boxes)."""
    torch.manual_seed(0)
    model32 = build_detector(two_stage_config(), ["Car"], GRID)
    cfg16 = two_stage_config()
    cfg16.roi_head = dataclasses.replace(cfg16.roi_head, first_stage_precision="bfloat16")
    model16 = build_detector(cfg16, ["Car"], GRID)
    model16.load_state_dict(model32.state_dict())
    rng = np.random.default_rng(0)
    batch = make_batch([synthetic_frame(rng), synthetic_frame(rng, 1)])
    model32.train()
    model16.train()
    first = model32.first_stage
    with torch.no_grad():  # float32: the proposals of the plain first stage, bit for bit
        outputs = first.dense_head(first.extract(batch).bev)
        plain = first.dense_head.proposals(outputs, model32.bev_grid, model32.roi_head.proposal_budget(True))
    features32, proposals32 = model32._propose(batch, training=True)
    for a, b in zip(plain, proposals32):
        assert torch.equal(a.boxes, b.boxes) and torch.equal(a.scores, b.scores)
    features16, proposals16 = model16._propose(batch, training=True)
    products = bfloat16_products_available()
    for a, b in zip(features32.sparse.stages, features16.sparse.stages):
        assert b.features.dtype == torch.float32
        if a.features.shape[1] < MIN_BFLOAT16_CHANNELS or not products:
            assert torch.equal(a.features, b.features)
        else:  # a 16-channel stage: its convolutions multiplied in bfloat16
            gap = (a.features - b.features).abs().max()
            assert 0 < gap <= 0.02 * a.features.abs().max()
    assert all(p.boxes.dtype == torch.float32 and p.scores.dtype == torch.float32 for p in proposals16)
    with torch.no_grad(), model16._bev_precision(batch.voxels.device, training=True):
        outputs16 = first.dense_head(first.bev_features(features16.sparse))
    for name, value in outputs.items():
        assert outputs16[name].dtype == torch.bfloat16
        scale = value.abs().max()
        assert 0 < (outputs16[name].float() - value).abs().max() <= 0.05 * scale, name
    model32.eval()
    model16.eval()
    for a, b in zip(model32.predict(batch), model16.predict(batch)):
        assert torch.equal(a.boxes, b.boxes) and torch.equal(a.scores, b.scores)


def test_auto_precision_is_bfloat16_only_where_the_device_computes_it_natively(monkeypatch):
    from cornerpoint3d.errors import ConfigError
    from cornerpoint3d.config_schema import from_dict
    from cornerpoint3d.models.config import DetectorConfig
    from cornerpoint3d.models.detectors import two_stage

    cpu = torch.device("cpu")
    assert two_stage.first_stage_dtype("float32", cpu) == torch.float32
    assert two_stage.first_stage_dtype("bfloat16", cpu) == torch.bfloat16
    for native in (False, True):
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: native, raising=False)
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False, raising=False)
        assert two_stage.native_bfloat16(cpu) is native
        assert two_stage.first_stage_dtype("auto", cpu) == (torch.bfloat16 if native else torch.float32)
    with pytest.raises(ValueError, match="first_stage_precision"):
        two_stage.first_stage_dtype("float16", cpu)
    with pytest.raises(ConfigError, match="roi_head.*first_stage_precision"):
        from_dict(DetectorConfig, {"head": {"type": "centre_heatmap"},
                                   "roi_head": {"type": "edgehead", "first_stage_precision": "float16"}})
