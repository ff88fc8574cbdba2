"""The heatmap heads' heading and score options: ``heading_coding: pi_periodic`` (with its
front/back classifier), ``corner_loss_weight`` and ``iou_score``, for the centre and the corner head.

Each option is off by default and then changes nothing (the state dict and the shipped models'
detections: ``test_models_regression.py``); these tests check what each does when on.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from cornerpoint3d.errors import ConfigError
from cornerpoint3d.models.config import HeatmapHeadConfig, PostProcessConfig
from cornerpoint3d.models.dense_heads import corner_geometry as cg
from cornerpoint3d.models.dense_heads.box_branches import rescore
from cornerpoint3d.models.dense_heads.heading_coding import (apply_front_back, decode_heading, encode_heading,
                                                             front_back_targets)
from cornerpoint3d.models.dense_heads.heatmap_head import HeatmapHead
from cornerpoint3d.models.dense_heads.keypoint_coding import CentreCoder, NearestCornerCoder
from cornerpoint3d.models.dense_heads.losses import bev_corner_loss, smooth_l1
from cornerpoint3d.models.dense_heads.targets import build_targets, neighbourhood_targets
from cornerpoint3d.models.ops.iou import bev_iou, paired_bev_iou

from test_models_heads import BEV, assert_same_boxes, random_boxes, separated_frames

HEAD_TYPES = ["centre_heatmap", "corner_heatmap"]
RANGE = [-10, -50, -10, 80, 50, 10]


def _head(head_type: str, **keys) -> HeatmapHead:
    return HeatmapHead(8, 2, HeatmapHeadConfig(type=head_type, **keys), RANGE)


# --- pi-periodic heading coding -------------------------------------------------------------

def test_heading_codes_round_trip_and_the_pi_periodic_code_is_blind_to_a_half_turn():
    yaw = torch.linspace(-3.1, 3.1, 101, dtype=torch.float64)
    torch.testing.assert_close(decode_heading(encode_heading(yaw, "cos_sin"), "cos_sin"), yaw)
    code = encode_heading(yaw, "pi_periodic")
    torch.testing.assert_close(code, encode_heading(yaw + math.pi, "pi_periodic"))
    half = decode_heading(code, "pi_periodic")
    assert torch.all(half.abs() <= math.pi / 2 + 1e-12)
    back = apply_front_back(half, front_back_targets(yaw))
    torch.testing.assert_close(cg.wrap_angle(back - yaw), torch.zeros_like(yaw), atol=1e-9, rtol=0)
    # the wrong bin turns the heading by pi
    flipped = apply_front_back(half, 1 - front_back_targets(yaw))
    torch.testing.assert_close(cg.wrap_angle(flipped - yaw).abs(), torch.full_like(yaw, math.pi), atol=1e-9, rtol=0)
    assert set(front_back_targets(yaw).tolist()) == {0, 1}
    with pytest.raises(ValueError, match="heading_coding"):
        encode_heading(yaw, "sin_cos")


@pytest.mark.parametrize("coder_cls", [CentreCoder, NearestCornerCoder])
def test_pi_periodic_encode_decode_round_trip(coder_cls):
    rng = np.random.default_rng(12)
    boxes = random_boxes(rng, 2000)
    boxes[:100, 6] = rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2], 100)
    coder = coder_cls(heading="pi_periodic")
    enc = coder.encode(torch.from_numpy(boxes), BEV)
    assert enc.codes.shape == (2000, coder.code_size)  # the same channels as cos_sin
    bins = front_back_targets(torch.from_numpy(boxes[:, 6]))
    assert_same_boxes(coder.decode(enc.cells, enc.codes.double(), BEV, bins), boxes)
    # without the bins the rectangle is the same and the heading is right modulo pi
    half = coder.decode(enc.cells, enc.codes.double(), BEV).numpy()
    np.testing.assert_allclose(half[:, :6], boxes[:, :6], atol=1e-4, rtol=1e-5)
    turn = np.remainder(half[:, 6] - boxes[:, 6] + math.pi / 2, math.pi) - math.pi / 2
    np.testing.assert_allclose(turn, 0.0, atol=1e-4)


@pytest.mark.parametrize("weight, nearest_only", [(0.0, True), (0.75, False)])
def test_a_half_turn_gives_the_corner_head_the_same_box(weight, nearest_only):
    """Why the corner-to-centre vector cannot tell front from back: from the same corner, the
    headings t and t + pi give the same four candidate boxes, and the vector picks the same one."""
    rng = np.random.default_rng(5)
    boxes = torch.from_numpy(random_boxes(rng, 300))
    corner = cg.corners_bev(boxes[:, :2], boxes[:, 3:5], boxes[:, 6])[torch.arange(300),
                                                                      cg.nearest_corner_index(boxes)]
    vec = boxes[:, :2] - corner + torch.from_numpy(rng.normal(0, 0.2, (300, 2)))
    yaw = boxes[:, 6] + torch.from_numpy(rng.normal(0, 0.05, 300))
    c1, y1 = cg.place_from_corner(corner, boxes[:, 3:5], yaw, vec, (0.0, 0.0), weight, nearest_only=nearest_only)
    c2, y2 = cg.place_from_corner(corner, boxes[:, 3:5], yaw + math.pi, vec, (0.0, 0.0), weight,
                                  nearest_only=nearest_only)
    torch.testing.assert_close(c1, c2)
    torch.testing.assert_close(cg.wrap_angle(y2 - y1).abs(), torch.full_like(y1, math.pi))


def _perfect_outputs(head: HeatmapHead, frames, labels):
    """Head outputs whose heatmap peaks, codes and front/back logits are the targets."""
    t = build_targets(head.coder, BEV, frames, labels, 2, 0.1, 2, 500, torch.device("cpu"))
    codes = torch.zeros(len(frames), head.coder.code_size, BEV.height, BEV.width)
    codes[t.batch_index, :, t.cells[:, 1], t.cells[:, 0]] = t.codes
    out = {"heatmap": torch.logit(t.heatmap.clamp(1e-6, 1 - 1e-6)), "codes": codes}
    if "dir" in head.extra:
        out["dir"] = torch.zeros(len(frames), 2, BEV.height, BEV.width)
        out["dir"][t.batch_index, front_back_targets(t.boxes[:, 6]), t.cells[:, 1], t.cells[:, 0]] = 5.0
    if "iou" in head.extra:
        out["iou"] = torch.ones(len(frames), 1, BEV.height, BEV.width)
    return out


@pytest.mark.parametrize("head_type", HEAD_TYPES)
def test_pi_periodic_head_decodes_perfect_outputs_into_the_ground_truth(head_type):
    rng = np.random.default_rng(7)
    frames, labels = separated_frames(rng)
    head = _head(head_type, heading_coding="pi_periodic", vote_radius=0,
                 postprocess=PostProcessConfig(score_threshold=0.99, iou_threshold=0.1))
    dets = head.decode(_perfect_outputs(head, frames, labels), BEV)
    for d, gt in zip(dets, frames):
        assert len(d.boxes) == len(gt)
        assert_same_boxes(d.boxes[torch.argsort(d.boxes[:, 0])], gt[torch.argsort(gt[:, 0])].double().numpy(),
                          atol=2e-4)


# --- the corner loss ------------------------------------------------------------------------

def test_corner_loss_is_zero_for_the_box_and_its_half_turn_and_smooth_l1_of_a_shift():
    gt = torch.tensor([[10.0, 2.0, -1.0, 4.0, 2.0, 1.5, 0.4], [30.0, -5.0, -1.0, 1.0, 0.8, 1.7, -2.0]])
    assert bev_corner_loss(gt, gt).item() == pytest.approx(0.0, abs=1e-6)
    turned = gt.clone()
    turned[:, 6] += math.pi
    assert bev_corner_loss(turned, gt).item() == pytest.approx(0.0, abs=1e-5)
    shifted = gt.clone()
    shifted[0, 0] += 0.5  # every corner 0.5 m off: smooth L1 (beta 1) 0.125; the other box is exact
    assert bev_corner_loss(shifted, gt).item() == pytest.approx(0.125 / 2, rel=1e-5)
    wider = gt.clone()
    wider[1, 4] += 4.0  # every corner 2 m off sideways: 2 - 0.5
    assert bev_corner_loss(wider, gt).item() == pytest.approx(1.5 / 2, rel=1e-5)
    assert bev_corner_loss(gt[:0], gt[:0]).item() == 0.0
    assert smooth_l1(torch.tensor([0.5, 2.0]), 1.0).tolist() == [0.125, 1.5]


@pytest.mark.parametrize("head_type", HEAD_TYPES)
@pytest.mark.parametrize("heading", ["cos_sin", "pi_periodic"])
def test_decoding_is_differentiable_for_the_corner_loss(head_type, heading):
    """The corner loss reaches every code it depends on, in the codes' dtype (float32)."""
    coder = _head(head_type, heading_coding=heading).coder
    rng = np.random.default_rng(9)
    boxes = torch.from_numpy(random_boxes(rng, 50)).float()
    enc = coder.encode(boxes, BEV)
    noisy = (enc.codes + 0.05 * torch.from_numpy(rng.normal(size=enc.codes.shape)).float()).requires_grad_(True)
    decoded = coder.decode(enc.cells, noisy, BEV)
    assert decoded.dtype == torch.float32 and decoded.requires_grad
    loss = bev_corner_loss(decoded, boxes)
    assert loss.item() > 0
    loss.backward()
    grad = noisy.grad.abs().sum(dim=0)
    assert torch.isfinite(noisy.grad).all()
    assert torch.all(grad[[0, 1, 3, 4, 6, 7]] > 0)  # offset, l, w, heading
    assert grad[2] == 0 and grad[5] == 0  # z and h do not move the BEV corners
    exact = coder.decode(enc.cells, enc.codes, BEV)
    assert bev_corner_loss(exact, boxes).item() == pytest.approx(0.0, abs=1e-4)


def test_box_losses_decode_half_precision_codes_in_float32():
    """Under float16 autocast the codes come as float16; the boxes are decoded in float32."""
    from cornerpoint3d.models.dense_heads.box_branches import box_losses

    head = _head("corner_heatmap", corner_loss_weight=1.0)
    frames, labels = separated_frames(np.random.default_rng(3), 1)
    t = build_targets(head.coder, BEV, frames, labels, 2, 0.1, 2, 500, torch.device("cpu"))
    reg = neighbourhood_targets(t, 1, BEV.width, BEV.height)
    loss = box_losses(head.cfg, head.coder, {}, reg, reg.codes.half(), BEV)["corner_loss"]
    assert loss.dtype == torch.float32 and loss.item() < 1e-4


# --- the IoU-aware score --------------------------------------------------------------------

def test_paired_bev_iou_is_the_diagonal_of_bev_iou():
    rng = np.random.default_rng(4)
    a = torch.from_numpy(random_boxes(rng, 60))
    b = a.clone()
    b[:, :2] += torch.from_numpy(rng.normal(0, 0.5, (60, 2)))
    b[:, 6] += torch.from_numpy(rng.normal(0, 0.3, 60))
    torch.testing.assert_close(paired_bev_iou(a, b), torch.diagonal(bev_iou(a, b)))
    torch.testing.assert_close(paired_bev_iou(a, a), torch.ones(60, dtype=torch.float64))
    assert paired_bev_iou(a.float(), b.float()).dtype == torch.float32


def test_rescore_blends_the_heatmap_score_with_the_predicted_iou():
    scores = torch.tensor([0.9, 0.4, 0.8])
    raw = torch.zeros(1, 1, 2, 2)
    raw[0, 0, 0, 0], raw[0, 0, 0, 1], raw[0, 0, 1, 1] = 0.6, -2.0, 1.0  # IoU 0.8, 0 (clamped), 1
    cells = torch.tensor([[0, 0], [1, 0], [1, 1]])
    got = rescore(scores, {"iou": raw}, 0, cells, 0.5)
    torch.testing.assert_close(got, torch.tensor([math.sqrt(0.9 * 0.8), 0.0, math.sqrt(0.8)]))
    torch.testing.assert_close(rescore(scores, {"iou": raw}, 0, cells, 0.0), scores)
    assert rescore(scores, {}, 0, cells, None) is scores


@pytest.mark.parametrize("head_type", HEAD_TYPES)
def test_iou_branch_targets_the_iou_of_the_decoded_box(head_type):
    """Perfect codes: target 2 * 1 - 1 = 1 at every regression cell; a prediction of -1 costs 2."""
    rng = np.random.default_rng(7)
    frames, labels = separated_frames(rng, 1)
    head = _head(head_type, iou_score=True, postprocess=PostProcessConfig(score_threshold=0.5, iou_threshold=0.1))
    assert head.cfg.iou_score_beta == 0.5
    t = build_targets(head.coder, BEV, frames, labels, 2, 0.1, 2, 500, torch.device("cpu"))
    reg = neighbourhood_targets(t, head.cfg.regression_radius, BEV.width, BEV.height)
    out = _perfect_outputs(head, frames, labels)
    out["codes"][reg.batch_index, :, reg.cells[:, 1], reg.cells[:, 0]] = reg.codes
    assert head.loss(out, frames, labels, BEV)["iou_loss"].item() == pytest.approx(0.0, abs=1e-4)
    out["iou"] = -torch.ones_like(out["iou"])
    assert head.loss(out, frames, labels, BEV)["iou_loss"].item() == pytest.approx(2.0, abs=1e-4)
    # decoding: a predicted IoU of 0 at every peak removes every detection (score 0)
    assert sum(len(d.boxes) for d in head.decode(out, BEV)) == 0


# --- config, state dict ---------------------------------------------------------------------

@pytest.mark.parametrize("head_type", HEAD_TYPES)
def test_options_default_off_and_add_channels_only_when_on(head_type):
    cfg = HeatmapHeadConfig(type=head_type)
    assert (cfg.heading_coding, cfg.corner_loss_weight, cfg.iou_score, cfg.iou_score_beta) == \
        ("cos_sin", 0.0, False, None)
    plain = _head(head_type).state_dict()
    assert not any(".dir." in k or ".iou." in k for k in plain)
    assert set(_head(head_type, corner_loss_weight=1.0).state_dict()) == set(plain)
    both = _head(head_type, heading_coding="pi_periodic", iou_score=True)
    added = set(both.state_dict()) - set(plain)
    assert added and all(k.startswith(("head.branches.dir.", "head.branches.iou.")) for k in added)
    assert both.head.branches["dir"][-1].out_channels == 2 and both.head.branches["iou"][-1].out_channels == 1
    for k, v in plain.items():  # the shared weights keep their shapes
        assert both.state_dict()[k].shape == v.shape
    _head(head_type).load_state_dict(plain)  # an old state dict loads unchanged (strict)


@pytest.mark.parametrize("keys, message", [
    ({"heading_coding": "sin_cos"}, "heading_coding"),
    ({"corner_loss_weight": -1.0}, "corner_loss_weight"),
    ({"direction_weight": -0.1}, "direction_weight"),
    ({"iou_weight": -0.1}, "iou_weight"),
    ({"iou_score_beta": 0.5}, "iou_score_beta needs iou_score"),
    ({"iou_score": True, "iou_score_beta": 1.5}, "iou_score_beta"),
])
def test_option_checks(keys, message):
    with pytest.raises(ValueError, match=message):
        HeatmapHeadConfig(type="corner_heatmap", **keys)


def test_options_from_a_config_file_dict():
    from cornerpoint3d.config_schema import from_dict
    from cornerpoint3d.models.config import DetectorConfig

    cfg = from_dict(DetectorConfig, {"head": {"type": "centre_heatmap", "heading_coding": "pi_periodic",
                                              "corner_loss_weight": 0.5, "iou_score": True}})
    assert (cfg.head.heading_coding, cfg.head.corner_loss_weight, cfg.head.iou_score_beta) == ("pi_periodic", 0.5, 0.5)
    with pytest.raises(ConfigError, match="heading_coding"):
        from_dict(DetectorConfig, {"head": {"type": "centre_heatmap", "heading_coding": "angle"}})


# --- a few training steps through the detector ----------------------------------------------

#: option -> (head keys, its loss, its weight, the branch whose weights it trains)
OPTIONS = {
    "pi_periodic": ({"heading_coding": "pi_periodic"}, "dir_loss", 0.2, "dir"),
    "corner_loss": ({"corner_loss_weight": 0.5}, "corner_loss", 0.5, "size"),
    "iou_score": ({"iou_score": True}, "iou_loss", 1.0, "iou"),
}


@pytest.mark.parametrize("name", ["centerpoint", "cornerpoint3d"])
@pytest.mark.parametrize("option", sorted(OPTIONS))
def test_a_few_training_steps_with_each_option(name, option):
    from cornerpoint3d.models.build import build_detector
    from test_models_detector import GRID, make_batch, synthetic_frame, tiny_config

    keys, loss_name, weight, branch = OPTIONS[option]
    torch.manual_seed(0)
    cfg = tiny_config(name, msgm=False)
    cfg.head = dataclasses.replace(cfg.head, **keys)
    model = build_detector(cfg, ["Car"], GRID)
    rng = np.random.default_rng(1)
    batch = make_batch([synthetic_frame(rng), synthetic_frame(rng, 2)])
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
    model.train()
    history = []
    for step in range(8):
        losses = model(batch)
        assert torch.isfinite(losses["loss"]) and torch.isfinite(losses[loss_name])
        assert set(losses) == {"loss", "hm_loss", "loc_loss", loss_name}
        assert losses["loss"].item() == pytest.approx(
            (losses["hm_loss"] + 2.0 * losses["loc_loss"] + weight * losses[loss_name]).item(), rel=1e-5)
        history.append(losses[loss_name].item())
        opt.zero_grad()
        losses["loss"].backward()
        if step == 0:
            params = dict(model.dense_head.named_parameters())
            watched = f"head.branches.{branch}.{(cfg.head.num_conv - 1) * 3}.weight"  # the output conv
            assert params[watched].grad is not None and params[watched].grad.abs().sum() > 0
        opt.step()
    assert history[-1] < history[0], history
    model.eval()
    dets = model.predict(batch)
    assert len(dets) == 2 and all(torch.isfinite(d.scores).all() for d in dets)
