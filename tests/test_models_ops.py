"""Shared torch box operations (models/ops) against geometry/ (the numpy owner of the conventions):
corners, nearest corner, rotated BEV / 3D IoU, fast NMS = the dense NMS, residual coder, anchors,
target assignment, proposal sampling, post-processing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from cornerpoint3d.geometry import boxes as gboxes
from cornerpoint3d.geometry import iou as giou
from cornerpoint3d.models.ops import corners as oc
from cornerpoint3d.models.ops.anchors import AnchorClass, all_anchors, class_anchors
from cornerpoint3d.models.ops.assigner import BACKGROUND, IGNORE, assign_targets
from cornerpoint3d.models.ops.box_coder import ResidualCoder
from cornerpoint3d.models.ops.iou import bev_iou, iou_3d, nearest_bev_iou
from cornerpoint3d.models.ops.nms import rotated_nms, rotated_nms_dense
from cornerpoint3d.models.config import PostProcessConfig
from cornerpoint3d.models.ops.postprocess import select
from cornerpoint3d.models.ops.sampler import sample_rois

ROOT = Path(__file__).resolve().parents[1]


def random_boxes(rng: np.random.Generator, n: int, extent: float = 6.0) -> np.ndarray:
    """Boxes ``(n, 7)`` in a small area (many overlaps), any heading, some thin."""
    return np.column_stack([rng.uniform(-extent, extent, (n, 2)), rng.uniform(-1, 1, n),
                            rng.uniform(0.2, 5, n), rng.uniform(0.2, 2.5, n), rng.uniform(0.5, 2, n),
                            rng.uniform(-2 * math.pi, 2 * math.pi, n)])


def t(a: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(a, dtype=torch.float64)


def bev_rows(b: np.ndarray) -> np.ndarray:
    return b[:, [0, 1, 3, 4, 6]]


# ---------------------------------------------------------------- corners
def test_corners_and_nearest_corner_follow_geometry():
    rng = np.random.default_rng(0)
    b = random_boxes(rng, 300, extent=30)
    np.testing.assert_allclose(oc.box_corners_bev(t(b)).numpy(), gboxes.corners_bev(b), atol=1e-12)
    for origin in ((0.0, 0.0), (3.0, -2.0)):
        assert oc.nearest_corner_index(t(b), origin).tolist() == gboxes.nearest_corner_index(b, origin).tolist()
        np.testing.assert_allclose(oc.nearest_corner(t(b), origin).numpy(), gboxes.nearest_corner(b, origin))


def test_nearest_corner_ties_go_to_the_lowest_index_as_in_geometry():
    side_on = np.array([[10.0, 0.0, 0.0, 4.0, 2.0, 1.5, 0.0],     # rear-left / rear-right tie
                        [0.0, 10.0, 0.0, 4.0, 2.0, 1.5, 0.0],     # rear-right / front-right tie
                        [-10.0, 0.0, 0.0, 4.0, 2.0, 1.5, math.pi / 2]])  # rear-right / front-right tie
    want = gboxes.nearest_corner_index(side_on)
    assert oc.nearest_corner_index(t(side_on)).tolist() == want.tolist() == [1, 2, 2]


# ---------------------------------------------------------------- IoU
def test_bev_and_3d_iou_match_geometry_on_random_boxes():
    rng = np.random.default_rng(1)
    a, b = random_boxes(rng, 120), random_boxes(rng, 90)
    got = bev_iou(t(a), t(b)).numpy()
    want = giou.bev_iou(bev_rows(a), bev_rows(b), frame="lidar")
    assert (want > 0).mean() > 0.05  # the case exercises overlaps
    np.testing.assert_allclose(got, want, atol=1e-9)
    np.testing.assert_allclose(iou_3d(t(a), t(b)).numpy(), giou.iou_3d_lidar(a, b), atol=1e-9)


@pytest.mark.parametrize("other, expected", [
    ([0, 0, 0, 4, 2, 1, 0], 1.0),                       # identical
    ([0, 0, 0, 4, 2, 1, math.pi], 1.0),                 # identical, turned around
    ([0, 0, 0, 2, 4, 1, math.pi / 2], 1.0),             # identical, l/w swapped
    ([2, 0, 0, 4, 2, 1, 0], 1 / 3),                     # half along l
    ([4, 0, 0, 4, 2, 1, 0], 0.0),                       # touching
    ([0, 0, 0, 2, 1, 1, 0.3], 0.25),                    # nested, any heading
    ([30, 0, 0, 4, 2, 1, 0], 0.0),                      # far apart
])
def test_bev_iou_hand_made(other, expected):
    box = torch.tensor([[0, 0, 0, 4, 2, 1, 0]], dtype=torch.float64)
    assert bev_iou(box, torch.tensor([other], dtype=torch.float64)).item() == pytest.approx(expected, abs=1e-9)


def test_3d_iou_counts_the_height_overlap():
    a = torch.tensor([[0, 0, 0, 4, 2, 2, 0]], dtype=torch.float64)
    b = torch.tensor([[0, 0, 1, 4, 2, 2, 0.0]], dtype=torch.float64)  # half the height shared
    assert iou_3d(a, b).item() == pytest.approx(1 / 3)
    assert iou_3d(a, b + torch.tensor([0, 0, 5, 0, 0, 0, 0])).item() == 0.0


def test_nearest_bev_iou_turns_boxes_to_the_nearest_axis():
    a = torch.tensor([[0, 0, 0, 4, 2, 1, 0.0]])
    b = torch.tensor([[0, 0, 0, 2, 4, 1, math.pi / 2], [1, 0, 0, 4, 2, 1, 0.2], [0, 0, 0, 4, 2, 1, 1.0]])
    np.testing.assert_allclose(nearest_bev_iou(a, b).numpy()[0], [1.0, 3 / 5, 1 / 3], atol=1e-6)


# ---------------------------------------------------------------- NMS
def nms_case(rng: np.random.Generator, n: int):
    """Head-like output: clusters of near-duplicate boxes around objects, plus scattered ones, score ties."""
    centres = random_boxes(rng, max(n // 8, 1), extent=40)
    b = centres[rng.integers(0, len(centres), n)] + rng.normal(0, 1, (n, 7)) * [0.4, 0.4, 0.1, 0.2, 0.1, 0.1, 0.3]
    b[:, 3:6] = np.abs(b[:, 3:6]) + 0.1
    scores = np.round(rng.uniform(0, 1, n), 2)  # ties
    return torch.as_tensor(b, dtype=torch.float32), torch.as_tensor(scores, dtype=torch.float32)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("threshold", [0.0, 0.1, 0.5, 0.7, 0.8, 0.95])
def test_fast_nms_keeps_exactly_what_the_dense_nms_keeps(seed, threshold):
    rng = np.random.default_rng(seed)
    boxes, scores = nms_case(rng, int(rng.integers(50, 800)))
    for pre_max, post_max in ((4096, 500), (300, 40)):
        want = rotated_nms_dense(boxes, scores, threshold, pre_max, post_max)
        got = rotated_nms(boxes, scores, threshold, pre_max, post_max)
        assert torch.equal(got, want)


def test_fast_nms_with_non_finite_boxes_matches_the_dense_nms():
    boxes, scores = nms_case(np.random.default_rng(9), 200)
    boxes[3, 0] = float("nan")
    boxes[7, 3] = float("inf")
    assert torch.equal(rotated_nms(boxes, scores, 0.1, 4096, 500), rotated_nms_dense(boxes, scores, 0.1, 4096, 500))


@pytest.mark.parametrize("name", ["centerpoint_sim-waymo", "cornerpoint3d_sim-waymo"])
def test_the_heads_detect_the_same_with_the_fast_nms(name, monkeypatch):
    """The shipped checkpoints' heads decode random heatmaps / codes identically with either NMS."""
    from cornerpoint3d.engine.inference import load_trained_model
    from cornerpoint3d.models.ops import postprocess

    model, _ = load_trained_model(ROOT / "checkpoints" / f"{name}.pt", torch.device("cpu"))
    head = model.dense_head
    bm = model.bev_grid
    g = torch.Generator().manual_seed(0)
    outputs = {"heatmap": torch.randn(2, head.num_classes, bm.height, bm.width, generator=g) * 2,
               "codes": torch.randn(2, head.coder.code_size, bm.height, bm.width, generator=g) * 0.5}
    fast = head.decode(outputs, bm)
    monkeypatch.setattr(postprocess, "rotated_nms", rotated_nms_dense)
    dense = head.decode(outputs, bm)
    assert sum(len(d.boxes) for d in fast) > 50
    for f, d in zip(fast, dense):
        assert torch.equal(f.boxes, d.boxes) and torch.equal(f.scores, d.scores) and torch.equal(f.labels, d.labels)


# ---------------------------------------------------------------- residual coder
@pytest.mark.parametrize("sincos", [False, True])
def test_residual_coder_round_trips(sincos):
    rng = np.random.default_rng(3)
    boxes, anchors = t(random_boxes(rng, 200, 40)), t(random_boxes(rng, 200, 40))
    coder = ResidualCoder(sincos=sincos)
    codes = coder.encode(boxes, anchors)
    assert codes.shape == (200, 8 if sincos else 7)
    back = coder.decode(codes, anchors)
    np.testing.assert_allclose(back[:, :6].numpy(), boxes[:, :6].numpy(), atol=1e-9)
    np.testing.assert_allclose(gboxes.wrap_angle(back[:, 6].numpy() - boxes[:, 6].numpy()), 0.0, atol=1e-9)


def test_residual_code_values():
    anchor = torch.tensor([[1.0, 2.0, -1.0, 4.0, 3.0, 2.0, 0.5]])
    box = torch.tensor([[6.0, 2.0, 0.0, 8.0, 3.0, 1.0, 0.7]])
    code = ResidualCoder().encode(box, anchor)[0]
    expected = [1.0, 0.0, 0.5, math.log(2), 0.0, math.log(0.5), 0.2]  # BEV diagonal 5, height 2
    np.testing.assert_allclose(code.numpy(), expected, atol=1e-6)
    assert ResidualCoder().encode(anchor, anchor).abs().max() == 0


# ---------------------------------------------------------------- anchors
CAR = AnchorClass("Car", size=(4.2, 2.0, 1.6), bottom=-1.8, matched_threshold=0.6, unmatched_threshold=0.45)
PED = AnchorClass("Pedestrian", size=(0.8, 0.6, 1.7), bottom=-1.6, matched_threshold=0.5, unmatched_threshold=0.35)


def test_anchors_cover_the_grid_at_two_rotations():
    a = class_anchors(CAR, (0, -10, -3, 20, 10, 1), (4, 5))
    assert a.shape == (4 * 5 * 2, 7)
    grid = a.reshape(4, 5, 2, 7)
    np.testing.assert_allclose(grid[0, 0, :, :2].numpy(), [[2, -7.5], [2, -7.5]])   # cell centres
    np.testing.assert_allclose(grid[3, 4, 0, :2].numpy(), [18, 7.5])
    np.testing.assert_allclose(grid[1, 2, :, 6].numpy(), [0, math.pi / 2], atol=1e-7)
    np.testing.assert_allclose(grid[..., 2].numpy(), -1.0)                          # bottom + h / 2
    np.testing.assert_allclose(grid[..., 3:6].reshape(-1, 3).numpy(), np.tile([4.2, 2.0, 1.6], (40, 1)), rtol=1e-6)
    assert [x.shape[0] for x in all_anchors([CAR, PED], (0, -10, -3, 20, 10, 1), (4, 5))] == [40, 40]


# ---------------------------------------------------------------- assigner
def anchors_at(*rows) -> torch.Tensor:
    return torch.tensor(rows, dtype=torch.float32)


def test_assigner_thresholds_and_forced_best_anchor():
    car_anchors = anchors_at([0, 0, 0, 4, 2, 1, 0],      # IoU 1 with gt 0: positive
                             [1.2, 0, 0, 4, 2, 1, 0],    # IoU 0.54 with gt 0: between thresholds, ignored
                             [30, 0, 0, 4, 2, 1, 0],     # nothing: background
                             [51.5, 0, 0, 4, 2, 1, 0],   # best anchor of gt 1 (IoU 0.45 < 0.6): forced
                             [53, 0, 0, 4, 2, 1, 0])     # IoU 0.14 with gt 1: background
    ped_anchors = anchors_at([0, 0, 0, 0.8, 0.6, 1, 0], [10, 10, 0, 0.8, 0.6, 1, 0])
    gt = torch.tensor([[0, 0, 0, 4, 2, 1, 0], [50, 0, 0, 4, 2, 1, 0], [10, 10, 0, 0.8, 0.6, 1, 0]])
    gt_labels = torch.tensor([0, 0, 1])
    iou = nearest_bev_iou(car_anchors, gt[:2])
    assert iou[1, 0] == pytest.approx(2.8 / 5.2) and iou[3, 1] == pytest.approx(2.5 / 5.5)
    targets = assign_targets([car_anchors, ped_anchors], [CAR, PED], gt, gt_labels, ResidualCoder())
    # the car GT at the pedestrian anchor 0 does not count: classes match their own boxes only
    assert targets.labels.tolist() == [1, IGNORE, BACKGROUND, 1, BACKGROUND, BACKGROUND, 2]
    assert targets.gt_index.tolist() == [0, -1, -1, 1, -1, -1, 2]
    flat = torch.cat([car_anchors, ped_anchors])
    np.testing.assert_allclose(targets.box_codes[3].numpy(), ResidualCoder().encode(gt[1:2], flat[3:4])[0].numpy())
    assert targets.box_codes[~targets.positive].abs().max() == 0


def test_assigner_without_boxes_makes_everything_background():
    a = anchors_at([0, 0, 0, 4, 2, 1, 0], [5, 0, 0, 4, 2, 1, 0])
    targets = assign_targets([a], [CAR], torch.zeros(0, 7), torch.zeros(0, dtype=torch.int64), ResidualCoder())
    assert targets.labels.tolist() == [BACKGROUND, BACKGROUND] and targets.gt_index.tolist() == [-1, -1]


def test_assigner_forces_every_tying_best_anchor():
    a = anchors_at([1, 0, 0, 4, 2, 1, 0], [-1, 0, 0, 4, 2, 1, 0])  # both IoU 0.6 ... of a longer box
    gt = torch.tensor([[0, 0, 0, 2, 2, 1, 0.0]])                   # IoU 0.4 with each: below matched
    targets = assign_targets([a], [CAR], gt, torch.tensor([0]), ResidualCoder())
    assert targets.labels.tolist() == [1, 1]


# ---------------------------------------------------------------- sampler
def test_sampler_fraction_thresholds_and_top_up():
    max_iou = torch.tensor([0.9] * 10 + [0.5] * 10 + [0.1] * 100)  # 10 fg, 10 neither, 100 bg
    s = sample_rois(max_iou, num=64, fg_fraction=0.5, fg_threshold=0.55, bg_threshold=0.25,
                    generator=torch.Generator().manual_seed(0))
    assert s.index.numel() == 64 and s.foreground.sum() == 10
    assert (max_iou[s.index[s.foreground]] == 0.9).all() and (max_iou[s.index[~s.foreground]] == 0.1).all()
    assert s.index.unique().numel() == 64
    few_bg = sample_rois(max_iou[:25], num=64, fg_fraction=0.25, fg_threshold=0.55, bg_threshold=0.25)
    assert few_bg.foreground.sum() == 10 and few_bg.index.numel() == 15  # fg tops up; no replacement
    again = sample_rois(max_iou, 64, 0.5, 0.55, 0.25, generator=torch.Generator().manual_seed(0))
    assert torch.equal(again.index, s.index)


# ---------------------------------------------------------------- post-processing
def test_postprocess_uses_the_train_or_test_budget():
    boxes, scores = nms_case(np.random.default_rng(5), 600)
    labels = torch.zeros(600, dtype=torch.int64)
    post = PostProcessConfig(score_threshold=0.2, iou_threshold=0.3, pre_max=100, post_max=20,
                             train=PostProcessConfig(score_threshold=0.3, iou_threshold=0.8, pre_max=500, post_max=300))
    for training, budget in ((True, post.train), (False, post)):
        kept = select(boxes, scores, labels, post, training)
        thr = budget.score_threshold
        above = torch.nonzero(scores > thr, as_tuple=True)[0]
        want = above[rotated_nms_dense(boxes[above], scores[above], budget.iou_threshold, budget.pre_max,
                                       budget.post_max)]
        assert torch.equal(kept, want) and kept.numel() <= budget.post_max and (scores[kept] > thr).all()
    assert post.budget(False).train is None and post.budget(True) == post.train


def test_postprocess_drops_boxes_whose_centre_is_outside_the_range_first():
    boxes, scores = nms_case(np.random.default_rng(6), 300)
    labels = torch.zeros(300, dtype=torch.int64)
    centre_range = torch.tensor([-5.0, -5.0, -10.0, 5.0, 5.0, 10.0])
    post = PostProcessConfig(score_threshold=0.1, iou_threshold=0.5, pre_max=50, post_max=10)
    kept = select(boxes, scores, labels, post, centre_range=centre_range)
    inside = torch.nonzero(((boxes[:, :3] >= centre_range[:3]) & (boxes[:, :3] <= centre_range[3:])).all(dim=1)
                           & (scores > 0.1), as_tuple=True)[0]
    assert 0 < inside.numel() < 300
    assert torch.equal(kept, inside[rotated_nms_dense(boxes[inside], scores[inside], 0.5, 50, 10)])


@pytest.mark.parametrize("values, message", [
    ({"score_threshold": 1.0}, "score_threshold must be in"), ({"iou_threshold": -0.1}, "iou_threshold must be in"),
    ({"pre_max": 0}, "pre_max must be > 0"), ({"post_max": 0}, "post_max must be > 0"),
    ({"train": PostProcessConfig(train=PostProcessConfig())}, "its own train must be unset"),
])
def test_postprocess_config_is_validated(values, message):
    with pytest.raises(ValueError, match=message):
        PostProcessConfig(**values)


def test_postprocess_per_class_keeps_overlapping_boxes_of_different_classes():
    boxes = torch.tensor([[0, 0, 0, 4, 2, 1, 0.0]] * 3)
    scores = torch.tensor([0.9, 0.8, 0.7])
    labels = torch.tensor([0, 1, 0])
    post = PostProcessConfig(score_threshold=0.0, iou_threshold=0.5, pre_max=10, post_max=10)
    assert select(boxes, scores, labels, PostProcessConfig(0.0, 0.5, 10, 10, per_class=True)).tolist() == [0, 1]
    assert select(boxes, scores, labels, post).tolist() == [0]
