"""SECOND's anchor head: anchors on the detector's grid, assignment, direction bins, decoding, training."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from cornerpoint3d.errors import ConfigError
from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.build import build_detector
from cornerpoint3d.models.config import AnchorClassConfig, AnchorHeadConfig, BackboneConfig, PostProcessConfig
from cornerpoint3d.models.dense_heads.anchor_head import AnchorHead, flatten_anchor_map
from cornerpoint3d.models.dense_heads.direction import apply_direction, direction_targets, limit_period
from cornerpoint3d.models.ops.corners import wrap_angle
from test_models_detector import GRID, make_batch, synthetic_frame, tiny_config

ROOT = Path(__file__).resolve().parents[1]
CAR = AnchorClassConfig(name="Car", size=(3.9, 1.6, 1.56), bottom=-1.78)
PED = AnchorClassConfig(name="Pedestrian", size=(0.8, 0.6, 1.73), bottom=-0.6, matched_threshold=0.5,
                        unmatched_threshold=0.35)
BEV = BEVGrid(x_min=0.0, y_min=-8.0, cell_x=0.8, cell_y=0.8, width=20, height=20)


def head(classes=(CAR, PED), **kw) -> AnchorHead:
    cfg = AnchorHeadConfig(type="anchor", anchors=list(classes), **kw)
    return AnchorHead(8, [c.name for c in classes], cfg, [-10, -20, -10, 30, 20, 10])


def unflatten(flat: torch.Tensor, num_classes: int, h: int, w: int) -> torch.Tensor:
    """Inverse of ``flatten_anchor_map``: ``(B, C*H*W*R, K)`` -> ``(B, C*R*K, H, W)``."""
    b, _, k = flat.shape
    return flat.reshape(b, num_classes, h, w, 2, k).permute(0, 1, 4, 5, 2, 3).reshape(b, -1, h, w)


# ---------------------------------------------------------------- direction classifier
def test_direction_bins_hand_made():
    yaw = torch.tensor([0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4, math.pi / 4 - 1e-6])
    # (yaw - pi/4) mod 2 pi = 7pi/4, pi/4, 3pi/4, 5pi/4, 0, 2pi - 1e-6  ->  bins of width pi
    assert direction_targets(yaw, math.pi / 4, 2).tolist() == [1, 0, 0, 1, 0, 1]
    assert direction_targets(yaw, 0.0, 4).tolist() == [0, 1, 2, 3, 0, 0]
    assert limit_period(torch.tensor([3.5]), 0.0, math.pi).item() == pytest.approx(3.5 - math.pi)
    assert limit_period(torch.tensor([-0.5]), 0.5, math.pi).item() == pytest.approx(-0.5)


def test_direction_decode_restores_the_heading_from_a_half_turn_blind_regression():
    g = torch.Generator().manual_seed(0)
    yaw = (torch.rand(500, generator=g, dtype=torch.float64) * 2 - 1) * math.pi
    noise = (torch.rand(500, generator=g, dtype=torch.float64) - 0.5) * 0.4  # +-0.2 rad
    flips = torch.randint(-2, 3, (500,), generator=g).double() * math.pi  # sin(p - t) cannot tell these apart
    bins = direction_targets(yaw, 0.78539, 2)
    decoded = apply_direction(yaw + noise + flips, bins, 0.78539, 0.0, 2)
    err = wrap_angle(decoded - yaw - noise)
    in_bin = limit_period(yaw - 0.78539, 0.0, math.pi)
    near_edge = (in_bin < 0.2) | (in_bin > math.pi - 0.2)  # the noise may cross into the other bin
    assert err[~near_edge].abs().max() < 1e-9  # the right half-turn
    edge = err[near_edge].abs()
    assert near_edge.any() and torch.minimum(edge, (edge - math.pi).abs()).max() < 1e-9  # right, or a half-turn off
    # the wrong bin turns the box by pi
    wrong = apply_direction(yaw, 1 - bins, 0.78539, 0.0, 2)
    assert (wrap_angle(wrong - yaw).abs() - math.pi).abs().max() < 1e-9


# ---------------------------------------------------------------- anchors and the output layout
def test_anchor_maps_line_up_with_the_anchors_on_the_detector_grid():
    h = head()
    anchors = h.anchors(BEV, torch.device("cpu"))
    assert [a.shape for a in anchors] == [(20 * 20 * 2, 7)] * 2
    flat = torch.cat(anchors)
    # a map whose box channels hold each cell's (ix, iy) and the anchor's rotation index
    maps = torch.zeros(1, 2 * 2 * 7, 20, 20)
    ys, xs = torch.meshgrid(torch.arange(20.0), torch.arange(20.0), indexing="ij")
    for a in range(4):  # a = class * 2 + rotation
        maps[0, a * 7 + 0], maps[0, a * 7 + 1], maps[0, a * 7 + 6] = xs, ys, a % 2
        maps[0, a * 7 + 3] = a // 2
    got = flatten_anchor_map(maps, 2, 2, 7)[0]
    torch.testing.assert_close(flat[:, 0], (got[:, 0] + 0.5) * 0.8)
    torch.testing.assert_close(flat[:, 1], (got[:, 1] + 0.5) * 0.8 - 8.0)
    torch.testing.assert_close(flat[:, 6], got[:, 6] * (math.pi / 2))
    sizes = torch.tensor([CAR.size, PED.size])[got[:, 3].long()]
    torch.testing.assert_close(flat[:, 3:6], sizes)
    torch.testing.assert_close(flat[:, 2], torch.where(got[:, 3] == 0, -1.78 + 0.78, -0.6 + 1.73 / 2))
    assert torch.equal(unflatten(flatten_anchor_map(maps, 2, 2, 7), 2, 20, 20), maps)


def test_anchors_must_name_the_classes_in_order(tmp_path):
    with pytest.raises(ValueError, match="same order"):
        AnchorHead(8, ["Pedestrian", "Car"], AnchorHeadConfig(type="anchor", anchors=[CAR, PED]), [0] * 6)
    cfg = tiny_config("centerpoint", False)
    cfg.head = AnchorHeadConfig(type="anchor", anchors=[CAR])
    with pytest.raises(ConfigError, match="model.head: anchors name"):
        build_detector(cfg, ["Car", "Pedestrian"], GRID)
    from cornerpoint3d.engine.config import load_experiment

    path = tmp_path / "second.yaml"
    base = ROOT / "configs/cpu/second_sim-waymo.yaml"
    path.write_text(f"_base_: {base}\ndata: {{class_names: [Car, Pedestrian]}}\n")
    with pytest.raises(ConfigError, match=r"second\.yaml: .*model\.head\.anchors name \['Car'\], but "
                                          r"data\.class_names are \['Car', 'Pedestrian'\]"):
        load_experiment(path)


def test_assignment_on_the_grid_hand_made():
    """A car box on an anchor centre: that yaw-0 anchor and its x neighbours are positive, its pi/2 twin
    is background; a pedestrian between anchors still gets its best anchor; no other class's anchor is positive."""
    h = head()
    car = torch.tensor([[8.4, 0.4, -1.0, 3.9, 1.6, 1.56, 0.0]])  # cell (10, 10) centre
    ped = torch.tensor([[2.0, -4.0, 0.265, 0.5, 0.5, 1.73, 0.3]])  # on a cell edge: between two anchors along y
    t = h.targets(torch.cat([car, ped]), torch.tensor([0, 1]), BEV)
    n = 20 * 20 * 2
    car_anchor = (10 * 20 + 10) * 2
    assert t.labels[car_anchor] == 1 and t.gt_index[car_anchor] == 0
    assert t.labels[car_anchor + 1] == 0  # IoU 0.26 < 0.45
    torch.testing.assert_close(t.box_codes[car_anchor], torch.zeros(7))
    ped_pos = torch.nonzero(t.labels[n:] == 2).flatten()
    assert len(ped_pos) >= 1 and (t.gt_index[n:][ped_pos] == 1).all()
    assert (t.labels[:n] == 2).sum() == 0 and (t.labels[n:] == 1).sum() == 0
    # the yaw-0 anchors one cell along x overlap it with IoU 3.1 x 1.6 / (2 x 6.24 - 4.96) = 0.66 >= 0.6;
    # one cell along y: 3.9 x 0.8 / (12.48 - 3.12) = 0.33 < 0.45
    assert torch.nonzero(t.labels[:n] > 0).flatten().tolist() == [car_anchor - 2, car_anchor, car_anchor + 2]
    assert t.labels[car_anchor + 40] == 0 and t.labels[car_anchor - 40] == 0


def test_perfect_outputs_give_zero_losses_and_decode_into_the_ground_truth():
    h = head(classes=(CAR,), postprocess=PostProcessConfig(score_threshold=0.5, iou_threshold=0.1))
    boxes = torch.tensor([[8.4, 0.4, -1.0, 3.9, 1.6, 1.56, 0.0],  # on its anchor
                          [4.1, -5.0, -0.9, 4.4, 1.8, 1.5, 2.9],  # near a pi (not pi/2) anchor: the dir bin matters
                          [12.3, 5.1, -1.1, 4.0, 1.7, 1.6, -1.4]])
    t = h.targets(boxes, torch.zeros(3, dtype=torch.int64), BEV)
    pos = t.labels > 0
    anchors = torch.cat(h.anchors(BEV, torch.device("cpu")))
    cls = torch.full((1, anchors.shape[0], 1), -30.0)
    cls[0, pos] = 30.0
    cls[0, t.labels < 0] = 0.0  # ignored anchors: any value, not counted
    gt_yaw = boxes[t.gt_index[pos], 6]
    dirs = torch.zeros(1, anchors.shape[0], 2)
    dirs[0, pos] = torch.nn.functional.one_hot(direction_targets(gt_yaw, 0.78539, 2), 2).float() * 40 - 20
    outputs = {"cls": unflatten(cls, 1, 20, 20), "box": unflatten(t.box_codes[None], 1, 20, 20),
               "dir": unflatten(dirs, 1, 20, 20)}
    losses = h.loss(outputs, [boxes], [torch.zeros(3, dtype=torch.int64)], BEV)
    assert losses["loc_loss"].item() < 1e-8 and losses["dir_loss"].item() < 1e-8 and losses["cls_loss"].item() < 1e-8
    bad = {k: v.clone() for k, v in outputs.items()}
    bad["box"] += 0.5
    assert h.loss(bad, [boxes], [torch.zeros(3, dtype=torch.int64)], BEV)["loc_loss"].item() > 0.1
    (det,) = h.decode(outputs, BEV)
    order = torch.argsort(det.boxes[:, 0])
    ref = boxes[torch.argsort(boxes[:, 0])]
    torch.testing.assert_close(det.boxes[order, :6], ref[:, :6], atol=1e-4, rtol=0)
    assert wrap_angle(det.boxes[order, 6] - ref[:, 6]).abs().max() < 1e-4
    assert det.scores.min() > 0.99 and det.labels.tolist() == [0, 0, 0]


def test_head_config_type_and_errors():
    from cornerpoint3d.config_schema import from_dict
    from cornerpoint3d.models.config import DetectorConfig

    cfg = from_dict(DetectorConfig, {"name": "second", "head": {"anchors": [{"name": "Car", "size": [4, 2, 1.5],
                                                                           "bottom": 0}]}})
    assert cfg.head.type == "anchor"  # only the anchor head has `anchors`: no ambiguity
    with pytest.raises(ConfigError, match="'head' needs a 'type:' .*centre_heatmap, corner_heatmap, anchor"):
        from_dict(DetectorConfig, {"head": {"postprocess": {"score_threshold": 0.2}}})  # a key every head type has
    with pytest.raises(ConfigError, match="anchors needs one entry"):
        from_dict(DetectorConfig, {"head": {"type": "anchor"}})
    with pytest.raises(ConfigError, match="unmatched_threshold"):
        from_dict(DetectorConfig, {"head": {"type": "anchor", "anchors": [
            {"name": "Car", "size": [4, 2, 1.5], "bottom": 0, "matched_threshold": 0.3}]}})


# ---------------------------------------------------------------- SECOND end to end
def second_config():
    cfg = tiny_config("centerpoint", False)
    cfg.name = "second"
    cfg.backbone_3d = BackboneConfig(channels=(8, 16, 16, 32), blocks_per_stage=(1, 1, 1, 1), out_channels=32,
                                     stage4_padding_z=1, residual=False)
    cfg.head = AnchorHeadConfig(type="anchor", postprocess=PostProcessConfig(iou_threshold=0.1), anchors=[
        AnchorClassConfig(name="Car", size=(4.1, 1.8, 1.6), bottom=-3.0)])
    return cfg


def test_second_forward_backward_predict_and_a_few_iterations():
    torch.manual_seed(0)
    model = build_detector(second_config(), ["Car"], GRID)
    assert model.backbone_3d.stage1[0][0].__class__.__name__ == "SubMConv3d"  # plain layers, no residual blocks
    assert model.feature_stride == 4 and model.dense_head.in_channels == 32
    rng = np.random.default_rng(0)
    batch = make_batch([synthetic_frame(rng), synthetic_frame(rng, 1)])
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    model.train()
    history = []
    for _ in range(6):
        losses = model(batch)
        assert set(losses) == {"loss", "cls_loss", "loc_loss", "dir_loss"} and torch.isfinite(losses["loss"])
        opt.zero_grad()
        losses["loss"].backward()
        if not history:
            assert not [n for n, p in model.named_parameters() if p.grad is None]
        opt.step()
        history.append(losses["loss"].item())
    assert history[-1] < history[0]
    model.eval()
    dets = model.predict(batch)
    assert len(dets) == 2 and all(d.boxes.shape[1:] == (7,) and d.scores.shape == d.labels.shape for d in dets)
