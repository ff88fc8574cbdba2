"""Dense-head pieces: Gaussian radius and splatting, losses, corner rules, box coding round trips, NMS."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from cornerpoint3d.geometry import boxes as gboxes
from cornerpoint3d.models.dense_heads import corner_geometry as cg
from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.dense_heads.keypoint_coding import CentreCoder, NearestCornerCoder
from cornerpoint3d.models.dense_heads.gaussian import draw_gaussian, gaussian_kernel, gaussian_radius, heatmap_radius
from cornerpoint3d.models.dense_heads.losses import clamped_sigmoid, heatmap_focal_loss, masked_l1_loss
from cornerpoint3d.models.dense_heads.targets import build_targets
from cornerpoint3d.models.ops.nms import rotated_nms

BEV = BEVGrid(x_min=0.0, y_min=-40.0, cell_x=0.4, cell_y=0.4, width=176, height=200)


def random_boxes(rng: np.random.Generator, n: int) -> np.ndarray:
    """Boxes well inside the BEV map, car-to-pedestrian sizes, any heading."""
    return np.column_stack([
        rng.uniform(3, 67, n), rng.uniform(-37, 37, n), rng.uniform(-2, 0, n),
        rng.uniform(0.5, 6, n), rng.uniform(0.5, 2.5, n), rng.uniform(0.8, 2.5, n),
        rng.uniform(-math.pi, math.pi, n),
    ])


def separated_frames(rng: np.random.Generator, n_frames: int = 2):
    """Per frame up to 6 boxes (``random_boxes``) more than 8 m apart, so that no two share a cell,
    as float32 ``(M_i, 7)``, and their class indices in {0, 1}."""
    frames = []
    for _ in range(n_frames):
        b = random_boxes(rng, 40)
        keep = [0]
        for i in range(1, 40):
            if np.all(np.hypot(*(b[keep, :2] - b[i, :2]).T) > 8) and len(keep) < 6:
                keep.append(i)
        frames.append(torch.from_numpy(b[keep]).float())
    return frames, [torch.from_numpy(rng.integers(0, 2, len(f))) for f in frames]


def assert_same_boxes(decoded: torch.Tensor, boxes: np.ndarray, atol: float = 1e-4) -> None:
    d = decoded.double().numpy()
    np.testing.assert_allclose(d[:, :6], boxes[:, :6], atol=atol, rtol=1e-5)
    dyaw = gboxes.wrap_angle(d[:, 6] - boxes[:, 6])  # yaw is regressed over the full 2 pi
    np.testing.assert_allclose(dyaw, 0.0, atol=atol)


# --- Gaussian radius (OpenPCDet's centernet_utils.gaussian_radius, including CornerNet's /2 quirk) ---

def test_gaussian_radius_kitti_car_openpcdet_value():
    # 3.9 x 1.6 m car, 0.05 m voxels, stride 4 -> 19.5 x 8 cells -> 5.23 -> 5
    r = gaussian_radius(3.9 / 0.05 / 4, 1.6 / 0.05 / 4, 0.1)
    assert r == pytest.approx(5.23, abs=0.005)
    assert heatmap_radius(3.9 / 0.05 / 4, 1.6 / 0.05 / 4, 0.1, 2) == 5


def test_gaussian_radius_waymo_car_clamped_to_min():
    r = gaussian_radius(4.8 / 0.1 / 8, 2.1 / 0.1 / 8, 0.1)
    assert r == pytest.approx(1.67, abs=0.005)
    assert heatmap_radius(4.8 / 0.1 / 8, 2.1 / 0.1 / 8, 0.1, 2) == 2


def test_gaussian_radius_is_the_quirky_third_case():
    # the correct root of case 3 would be (-b + sqrt(b^2 - 4ac)) / (2a); the quirk divides (b + sqrt) by 2
    h, w, o = 10.0, 4.0, 0.1
    a, b, c = 4 * o, -2 * o * (h + w), (o - 1) * w * h
    assert gaussian_radius(h, w, o) == pytest.approx((b + math.sqrt(b * b - 4 * a * c)) / 2)
    assert gaussian_radius(h, w, o) != pytest.approx((-b + math.sqrt(b * b - 4 * a * c)) / (2 * a))


def test_draw_gaussian_peak_sigma_crop_and_max():
    hm = torch.zeros(10, 12)
    draw_gaussian(hm, 1, 2, 2)
    assert hm[2, 1] == 1.0
    sigma = 5 / 6
    assert hm[2, 2].item() == pytest.approx(math.exp(-1 / (2 * sigma * sigma)), rel=1e-6)
    assert hm[:, 4:].abs().sum() == 0 and hm[5:].abs().sum() == 0
    before = hm.clone()
    draw_gaussian(hm, 2, 2, 2)  # overlapping peak: element-wise max, not sum
    assert hm.max() == 1.0 and hm[2, 2] == 1.0 and torch.all(hm >= before)
    draw_gaussian(hm, 50, 50, 2)  # outside: nothing drawn
    assert gaussian_kernel(3).shape == (7, 7)


# --- losses ------------------------------------------------------------------------------

def test_focal_loss_matches_hand_computation():
    prob = torch.tensor([0.9, 0.2, 0.6, 0.05]).reshape(1, 1, 1, 4)
    gt = torch.tensor([1.0, 0.5, 0.0, 1.0]).reshape(1, 1, 1, 4)
    pos = math.log(0.9) * 0.1 ** 2 + math.log(0.05) * 0.95 ** 2
    neg = math.log(0.8) * 0.2 ** 2 * 0.5 ** 4 + math.log(0.4) * 0.6 ** 2 * 1.0
    expected = -(pos + neg) / 2
    assert heatmap_focal_loss(prob, gt).item() == pytest.approx(expected, rel=1e-5)


def test_focal_loss_without_positives_is_not_divided_by_zero():
    prob = torch.full((1, 1, 2, 2), 0.3)
    loss = heatmap_focal_loss(prob, torch.zeros(1, 1, 2, 2))
    assert loss.item() == pytest.approx(-4 * math.log(0.7) * 0.09, rel=1e-5)


def test_clamped_sigmoid_bounds():
    p = clamped_sigmoid(torch.tensor([-100.0, 0.0, 100.0]))
    assert p[0] == pytest.approx(1e-4) and p[2] == pytest.approx(1 - 1e-4) and p[1] == 0.5


def test_masked_l1_averages_over_objects_and_weights_channels():
    pred = torch.tensor([[1.0, 2.0], [3.0, 4.0]])
    tgt = torch.tensor([[0.0, 2.0], [1.0, 0.0]])
    w = torch.tensor([1.0, 0.5])
    assert masked_l1_loss(pred, tgt, w).item() == pytest.approx((1 + 2) / 2 * 1.0 + (0 + 4) / 2 * 0.5)
    assert masked_l1_loss(pred[:0], tgt[:0], w).item() == 0.0


# --- corner rules (torch vs the numpy geometry) -----------------------------------------

def test_nearest_corner_index_matches_geometry():
    rng = np.random.default_rng(1)
    b = random_boxes(rng, 500)
    b[:50, 6] = rng.choice([0.0, math.pi / 2, -math.pi / 2, math.pi], 50)  # axis-aligned cases
    b[:20, 1] = 0.0  # straight ahead and side-on: exact ties between two corners
    ref = gboxes.nearest_corner_index(b)
    got = cg.nearest_corner_index(torch.from_numpy(b)).numpy()
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_allclose(cg.corners_bev(torch.from_numpy(b[:, :2]), torch.from_numpy(b[:, 3:5]),
                                              torch.from_numpy(b[:, 6])).numpy(), gboxes.corners_bev(b))


def test_nearest_corner_ties_go_to_lowest_index():
    box = np.array([[10.0, 0.0, 0.0, 4.0, 2.0, 1.5, math.pi]])  # front faces the sensor: FL and FR equidistant
    assert cg.nearest_corner_index(torch.from_numpy(box)).item() == gboxes.nearest_corner_index(box)[0] == 0


# --- coding round trips -----------------------------------------------------------------

def test_coder_sizes_match_the_config_constants():
    from cornerpoint3d.models.config import CODE_SIZES
    from cornerpoint3d.models.dense_heads.keypoint_coding import CODERS
    assert {k: c().code_size for k, c in CODERS.items()} == CODE_SIZES


@pytest.mark.parametrize("coder_cls", [CentreCoder, NearestCornerCoder])
def test_encode_decode_round_trip(coder_cls):
    rng = np.random.default_rng(2)
    boxes = random_boxes(rng, 2000)
    boxes[:100, 6] = rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2], 100)
    boxes[:40, 1] = 0.0
    coder = coder_cls()
    enc = coder.encode(torch.from_numpy(boxes), BEV)
    assert enc.codes.shape == (2000, coder.code_size)
    off = enc.codes[:, :2]
    assert torch.all((off >= 0) & (off < 1))
    assert_same_boxes(coder.decode(enc.cells, enc.codes, BEV), boxes)


def test_corner_keypoint_is_the_nearest_corner():
    rng = np.random.default_rng(3)
    boxes = random_boxes(rng, 300)
    enc = NearestCornerCoder().encode(torch.from_numpy(boxes), BEV)
    keypoint = BEV.to_metres(enc.cells.double() + enc.codes[:, :2].double()).numpy()
    np.testing.assert_allclose(keypoint, gboxes.nearest_corner(boxes), atol=1e-4)
    np.testing.assert_allclose(enc.codes[:, 8:].numpy(), boxes[:, :2] - gboxes.nearest_corner(boxes), atol=1e-4)


def test_corner_decoding_survives_a_noisy_center_vector():
    """The nearest-corner rule leaves <= 2 candidates; a vector off by 30 cm still picks the right one."""
    rng = np.random.default_rng(4)
    boxes = random_boxes(rng, 1000)
    boxes[:, 3] = rng.uniform(3.5, 5.0, 1000)
    boxes[:, 4] = rng.uniform(1.5, 2.0, 1000)
    coder = NearestCornerCoder()
    enc = coder.encode(torch.from_numpy(boxes), BEV)
    codes = enc.codes.clone()
    noise = torch.from_numpy(rng.normal(0, 1, (1000, 2))).float()
    codes[:, 8:] += 0.3 * noise / noise.norm(dim=1, keepdim=True)
    assert_same_boxes(coder.decode(enc.cells, codes, BEV), boxes)


def test_corner_decoding_without_vector_yields_a_box_whose_nearest_corner_is_the_prediction():
    rng = np.random.default_rng(5)
    boxes = random_boxes(rng, 500)
    coder = NearestCornerCoder()
    enc = coder.encode(torch.from_numpy(boxes), BEV)
    codes = enc.codes.clone()
    codes[:, 8:] = 0.0  # uninformative vector: any valid candidate will do
    dec = coder.decode(enc.cells, codes, BEV).double().numpy()
    np.testing.assert_allclose(gboxes.nearest_corner(dec), gboxes.nearest_corner(boxes), atol=1e-4)


def test_every_corner_has_one_or_two_valid_candidates():
    rng = np.random.default_rng(6)
    boxes = random_boxes(rng, 2000)
    boxes[:500, :2] = rng.uniform(-3, 3, (500, 2))  # near the sensor: the two-candidate case is common
    b = torch.from_numpy(boxes)
    corner = torch.from_numpy(gboxes.nearest_corner(boxes))
    valid = cg.candidate_validity(corner, b[:, 3:5], b[:, 6], (0.0, 0.0))
    counts = valid.sum(dim=1)
    assert set(counts.tolist()) == {1, 2, 4}
    # four only when the sensor is within half a length and half a width of the corner
    q = torch.stack([cg.rotate(-corner, -b[:, 6])[:, 0].abs() < b[:, 3] / 2,
                     cg.rotate(-corner, -b[:, 6])[:, 1].abs() < b[:, 4] / 2], 1)
    assert torch.equal(counts == 4, q.all(dim=1))
    assert torch.equal(counts == 2, q.sum(dim=1) == 1)
    # the true box is always among the valid candidates
    true_idx = torch.from_numpy(gboxes.nearest_corner_index(boxes))
    assert valid[torch.arange(2000), true_idx].all()


def test_pick_candidate_prefers_valid_and_falls_back_to_nearest():
    dist = torch.tensor([[0.1, 2.0, 3.0, 0.5], [0.1, 2.0, 3.0, 0.5]])
    valid = torch.tensor([[False, True, False, True], [False, False, False, False]])
    assert cg.pick_candidate(dist, valid).tolist() == [3, 0]


# --- targets ------------------------------------------------------------------------------

def test_targets_heatmap_peaks_and_codes():
    boxes = torch.tensor([[20.0, 0.0, -1.0, 4.0, 1.8, 1.5, 0.3], [40.0, 10.0, -1.0, 0.8, 0.6, 1.7, 1.0],
                          [30.0, 0.0, -1.0, 0.0, 1.0, 1.0, 0.0]])  # the last is degenerate: skipped
    labels = torch.tensor([0, 1, 0])
    t = build_targets(CentreCoder(), BEV, [boxes, boxes[:0]], [labels, labels[:0]], 2, 0.1, 2, 500, torch.device("cpu"))
    assert t.heatmap.shape == (2, 2, 200, 176)
    assert t.cells.shape == (2, 2) and t.batch_index.tolist() == [0, 0]
    assert t.heatmap[0, 0, 100, 50] == 1.0 and t.heatmap[0, 1, 125, 100] == 1.0
    assert t.heatmap[1].sum() == 0 and int((t.heatmap == 1).sum()) == 2
    with pytest.raises(ValueError, match="class index"):
        build_targets(CentreCoder(), BEV, [boxes], [torch.tensor([0, 5, 0])], 2, 0.1, 2, 500, torch.device("cpu"))


# --- NMS ----------------------------------------------------------------------------------

def test_rotated_nms_suppresses_overlaps_only():
    boxes = torch.tensor([[10.0, 0, 0, 4, 2, 1.5, 0.0], [10.2, 0.1, 0, 4, 2, 1.5, 0.05],
                          [10.0, 0, 0, 4, 2, 1.5, math.pi / 2], [30.0, 5, 0, 4, 2, 1.5, 0.0]])
    scores = torch.tensor([0.5, 0.9, 0.4, 0.3])
    keep = rotated_nms(boxes, scores, iou_threshold=0.5, pre_max=100, post_max=100)
    # box 1 (best) suppresses 0 (IoU ~0.85); box 2 is crossed (IoU 1/3 with box 1): kept; 3 is far
    assert keep.tolist() == [1, 2, 3]
    assert rotated_nms(boxes, scores, 0.5, pre_max=100, post_max=2).tolist() == [1, 2]
    assert rotated_nms(boxes, scores, 0.5, pre_max=1, post_max=100).tolist() == [1]
    assert rotated_nms(boxes[:0], scores[:0], 0.5, 10, 10).numel() == 0


@pytest.mark.parametrize("head_type", ["centre_heatmap", "corner_heatmap"])
def test_dense_head_decodes_perfect_outputs_into_the_ground_truth(head_type):
    from cornerpoint3d.models.config import HeatmapHeadConfig, PostProcessConfig
    from cornerpoint3d.models.dense_heads.heatmap_head import HeatmapHead

    rng = np.random.default_rng(7)
    frames, labels = separated_frames(rng)
    cfg = HeatmapHeadConfig(type=head_type, vote_radius=0, postprocess=PostProcessConfig(score_threshold=0.99,
                                                                                        iou_threshold=0.1))
    head = HeatmapHead(8, 2, cfg, [-10, -50, -10, 80, 50, 10])
    coder = head.coder
    t = build_targets(coder, BEV, frames, labels, 2, 0.1, 2, 500, torch.device("cpu"))
    codes = torch.zeros(2, coder.code_size, BEV.height, BEV.width)
    codes[t.batch_index, :, t.cells[:, 1], t.cells[:, 0]] = t.codes
    logits = torch.logit(t.heatmap.clamp(1e-6, 1 - 1e-6))
    dets = head.decode({"heatmap": logits, "codes": codes}, BEV)
    for d, gt, lab in zip(dets, frames, labels):
        assert len(d.boxes) == len(gt)
        order = torch.argsort(d.boxes[:, 0])
        ref = torch.argsort(gt[:, 0])
        assert_same_boxes(d.boxes[order], gt[ref].double().numpy(), atol=2e-4)
        assert torch.equal(d.labels[order], lab[ref])


@pytest.mark.parametrize("kernel, expected", [(1, 3), (3, 1)])
def test_peak_extraction_keeps_only_local_maxima(kernel, expected):
    """A corner peak with two strong neighbours yields one detection with peak extraction."""
    from cornerpoint3d.models.config import HeatmapHeadConfig, PostProcessConfig
    from cornerpoint3d.models.dense_heads.heatmap_head import HeatmapHead

    cfg = HeatmapHeadConfig(type="corner_heatmap", peak_kernel=kernel,
                            postprocess=PostProcessConfig(score_threshold=0.5, iou_threshold=1.0))
    head = HeatmapHead(8, 1, cfg, [-10, -50, -10, 80, 50, 10])
    coder = head.coder
    heat = torch.zeros(1, 1, BEV.height, BEV.width)
    heat[0, 0, 100, 50], heat[0, 0, 100, 51], heat[0, 0, 101, 50] = 0.9, 0.7, 0.6
    codes = torch.zeros(1, coder.code_size, BEV.height, BEV.width)
    codes[:, 3:6] = math.log(2.0)  # 2 m cubes
    codes[:, 6] = 1.0  # yaw 0
    dets = head.decode({"heatmap": torch.logit(heat.clamp(1e-6, 1 - 1e-6)), "codes": codes}, BEV)
    assert len(dets[0].boxes) == expected
    assert dets[0].scores.max().item() == pytest.approx(0.9, abs=1e-5)


# --- regression targets around the keypoint cell ----------------------------------------

def test_neighbourhood_targets_decode_every_cell_to_the_same_box():
    """Every neighbour's codes, decoded at that neighbour, give back the ground-truth box."""
    from cornerpoint3d.models.dense_heads.targets import neighbourhood_targets

    coder = NearestCornerCoder()
    boxes = torch.tensor([[20.0, 5.0, -1.0, 4.5, 1.9, 1.6, 0.4], [50.0, -20.0, -1.0, 4.0, 1.8, 1.5, -2.0]])
    t = build_targets(coder, BEV, [boxes], [torch.tensor([0, 0])], 1, 0.1, 2, 500, torch.device("cpu"))
    r = neighbourhood_targets(t, 1, BEV.width, BEV.height)
    assert r.cells.shape[0] == 18 and r.codes.shape == (18, coder.code_size)
    assert torch.equal(r.heatmap, t.heatmap)
    decoded = coder.decode(r.cells, r.codes.double(), BEV)
    for i in range(2):
        mine = (r.cells - t.cells[i]).abs().max(dim=1).values <= 1
        assert int(mine.sum()) == 9
        assert_same_boxes(decoded[mine], boxes[i].double().numpy()[None].repeat(9, 0), atol=1e-4)
    assert neighbourhood_targets(t, 0, BEV.width, BEV.height) is t
    with pytest.raises(ValueError, match="radius"):
        neighbourhood_targets(t, -1, BEV.width, BEV.height)


def test_neighbourhood_targets_clip_at_the_map_edge_and_share_cells_by_distance():
    from cornerpoint3d.models.dense_heads.targets import HeadTargets, neighbourhood_targets

    heat = torch.zeros(1, 1, 5, 5)
    # object 0 in the corner cell (0, 0), object 1 in (1, 1); they compete for (1, 0), (0, 1), (1, 1)...
    t = HeadTargets(heat, torch.tensor([0, 0]), torch.tensor([[0, 0], [1, 1]]),
                    torch.tensor([[0.2, 0.3, 1.0], [0.9, 0.9, 2.0]]))
    r = neighbourhood_targets(t, 1, 5, 5)
    got = {tuple(c): k for c, k in zip(r.cells.tolist(), r.codes.tolist())}
    assert len(got) == r.cells.shape[0] == 9  # 4 cells of object 0 inside the map, 9 of object 1, 4 shared
    assert all(0 <= x < 5 and 0 <= y < 5 for x, y in got)
    # (1, 0): keypoint 0 at (0.2, 0.3) is 1.31 cells from the centre (1.5, 0.5), keypoint 1 at (1.9, 1.9) 1.46
    assert got[(1, 0)][2] == 1.0 and got[(1, 0)][:2] == pytest.approx([-0.8, 0.3])
    assert got[(0, 0)][2] == 1.0 and got[(1, 1)][2] == 2.0 and got[(2, 2)][2] == 2.0
    assert got[(2, 2)][:2] == pytest.approx([-0.1, -0.1])


def test_corner_head_trains_the_neighbour_cells_by_default():
    from cornerpoint3d.models.config import HeatmapHeadConfig

    assert HeatmapHeadConfig(type="corner_heatmap").regression_radius == 1
    assert HeatmapHeadConfig(type="centre_heatmap").regression_radius == 0
    assert HeatmapHeadConfig(type="corner_heatmap", regression_radius=0).regression_radius == 0
    with pytest.raises(ValueError, match="regression_radius"):
        HeatmapHeadConfig(type="corner_heatmap", regression_radius=-1)


def test_head_loss_sees_the_neighbour_cells():
    """With radius 1 a wrong code at a neighbour cell raises the regression loss; with 0 it does not."""
    from cornerpoint3d.models.config import HeatmapHeadConfig
    from cornerpoint3d.models.dense_heads.heatmap_head import HeatmapHead

    coder = NearestCornerCoder()
    boxes = [torch.tensor([[20.0, 5.0, -1.0, 4.5, 1.9, 1.6, 0.4]])]
    labels = [torch.tensor([0])]
    t = build_targets(coder, BEV, boxes, labels, 1, 0.1, 2, 500, torch.device("cpu"))
    from cornerpoint3d.models.dense_heads.targets import neighbourhood_targets

    r = neighbourhood_targets(t, 1, BEV.width, BEV.height)
    codes = torch.zeros(1, coder.code_size, BEV.height, BEV.width)
    codes[0, :, r.cells[:, 1], r.cells[:, 0]] = r.codes.T
    outputs = {"heatmap": torch.zeros(1, 1, BEV.height, BEV.width), "codes": codes}
    losses = {}
    for radius in (0, 1):
        head = HeatmapHead(8, 1, HeatmapHeadConfig(type="corner_heatmap", regression_radius=radius),
                           [-10, -50, -10, 80, 50, 10])
        perfect = head.loss(outputs, boxes, labels, BEV)["loc_loss"].item()
        bad = {k: v.clone() for k, v in outputs.items()}
        cx, cy = t.cells[0].tolist()
        bad["codes"][0, 3, cy + 1, cx + 1] += 5.0  # a wrong log-length at a diagonal neighbour
        losses[radius] = (perfect, head.loss(bad, boxes, labels, BEV)["loc_loss"].item())
    assert losses[0][0] == pytest.approx(0.0, abs=1e-5) and losses[0][1] == pytest.approx(0.0, abs=1e-5)
    assert losses[1][0] == pytest.approx(0.0, abs=1e-5) and losses[1][1] == pytest.approx(5.0 / 9, rel=1e-4)  # L1 5 over 9 cells (before loc_weight)


def test_sensor_direction_channels():
    from cornerpoint3d.models.necks.sensor_direction import SensorDirection, sensor_direction_map

    bm = BEVGrid(x_min=-4.0, y_min=-4.0, cell_x=1.0, cell_y=1.0, width=8, height=8)
    d = sensor_direction_map(bm, (0.0, 0.0), torch.zeros(2, 3, 8, 8))
    assert d.shape == (1, 2, 8, 8)
    torch.testing.assert_close(d.norm(dim=1), torch.ones(1, 8, 8))
    # cell (x=7, y=4) has its centre at (3.5, 0.5): direction (0.99, 0.14)
    torch.testing.assert_close(d[0, :, 4, 7], torch.tensor([3.5, 0.5]) / math.hypot(3.5, 0.5))
    neck = SensorDirection(8, (0.0, 0.0))
    assert neck.out_channels == 10 and neck.stride == 1
    x = torch.randn(2, 8, 8, 8)
    out = neck(x, bm)
    assert out.shape == (2, 10, 8, 8) and torch.equal(out[:, :8], x) and torch.equal(out[1, 8:], d[0])
    shifted = SensorDirection(8, (3.5, 0.5))(x, bm)  # the sensor at that cell centre: zero there
    assert shifted[0, 8:, 4, 7].abs().max() < 1e-6


# --- heading refinement from the corner-to-centre vector ------------------------------------

def _corner_case():
    box = torch.tensor([[20.0, 6.0, -1.0, 4.8, 2.1, 1.7, 0.3]], dtype=torch.float64)
    j = cg.nearest_corner_index(box)
    corner = cg.corners_bev(box[:, :2], box[:, 3:5], box[:, 6])[0, j]
    return box, corner, box[:, :2] - corner


def test_vector_yaw_recovers_the_heading():
    box, corner, vec = _corner_case()
    j = cg.nearest_corner_index(box)
    torch.testing.assert_close(cg.vector_yaw(box[:, 3:5], vec, j), box[:, 6])


@pytest.mark.parametrize("weight, expected_error_deg", [(0.0, 5.0), (0.75, 1.25), (1.0, 0.0)])
def test_place_from_corner_moves_the_heading_towards_the_vector_and_keeps_the_corner(weight, expected_error_deg):
    box, corner, vec = _corner_case()
    wrong_yaw = box[:, 6] + math.radians(5.0)
    centers, yaw = cg.place_from_corner(corner, box[:, 3:5], wrong_yaw, vec, (0.0, 0.0), yaw_from_vector=weight)
    assert math.degrees(abs((yaw - box[:, 6]).item())) == pytest.approx(expected_error_deg, abs=1e-6)
    rebuilt = torch.cat([centers, box[:, 2:6], yaw[:, None]], dim=1)
    j = cg.nearest_corner_index(rebuilt)
    torch.testing.assert_close(cg.corners_bev(rebuilt[:, :2], rebuilt[:, 3:5], rebuilt[:, 6])[0, j], corner)


def test_place_from_corner_ignores_a_vector_that_points_elsewhere():
    box, corner, vec = _corner_case()
    rot = torch.tensor([[math.cos(1.0), -math.sin(1.0)], [math.sin(1.0), math.cos(1.0)]], dtype=torch.float64)
    off = vec @ rot.T  # 57 degrees away: more than max_yaw_change (0.5 rad)
    plain, plain_yaw = cg.place_from_corner(corner, box[:, 3:5], box[:, 6], off, (0.0, 0.0))
    centers, yaw = cg.place_from_corner(corner, box[:, 3:5], box[:, 6], off, (0.0, 0.0), yaw_from_vector=0.75)
    torch.testing.assert_close(yaw, box[:, 6])
    torch.testing.assert_close(centers, plain)


def test_corner_coder_round_trip_with_heading_refinement():
    rng = np.random.default_rng(3)
    boxes = random_boxes(rng, 200)
    coder = NearestCornerCoder(yaw_from_vector=0.75)
    enc = coder.encode(torch.from_numpy(boxes), BEV)
    assert_same_boxes(coder.decode(enc.cells, enc.codes.double(), BEV), boxes, atol=2e-4)


# --- choosing the candidate box and voting over the neighbour cells ---------------------

def _abreast_case():
    """A car abreast of the sensor whose predicted heading is 6 degrees off: with that heading
    the nearest-corner test rules out the true box."""
    box = torch.tensor([[0.3, 10.0, -1.0, 4.6, 1.9, 1.6, 0.0]], dtype=torch.float64)
    j = cg.nearest_corner_index(box)
    corner = cg.corners_bev(box[:, :2], box[:, 3:5], box[:, 6])[0, j]
    return box, corner, box[:, :2] - corner, box[:, 6] - math.radians(6.0)  # far end turned towards the sensor


def test_nearest_corner_test_with_a_wrong_heading_rules_out_the_true_box():
    box, corner, vec, yaw = _abreast_case()
    centers = cg.candidate_centers(corner, box[:, 3:5], yaw)
    right = torch.linalg.norm(centers[0] - box[0, :2], dim=1).argmin()
    assert not cg.candidate_validity(corner, box[:, 3:5], yaw, (0.0, 0.0))[0, right]  # the premise
    paper = cg.place_from_corner(corner, box[:, 3:5], yaw, vec, (0.0, 0.0), nearest_only=True)[0]
    assert torch.linalg.norm(paper - box[:, :2]).item() > 1.5  # a box on another side of the corner


@pytest.mark.parametrize("weight", [0.0, 0.75])
def test_all_candidates_lets_the_vector_pick_the_true_box(weight):
    box, corner, vec, yaw = _abreast_case()
    centers, new_yaw = cg.place_from_corner(corner, box[:, 3:5], yaw, vec, (0.0, 0.0), yaw_from_vector=weight,
                                            nearest_only=False)
    # the only error left is the heading's, turned about the corner: 6 degrees, or 1.5 after the pull
    assert math.degrees(abs(new_yaw.item() - box[0, 6].item())) == pytest.approx(6.0 * (1 - weight), abs=1e-6)
    assert torch.linalg.norm(centers - box[:, :2]).item() < 0.3
    rebuilt = torch.cat([centers, box[:, 2:6], new_yaw[:, None]], dim=1)
    corners = cg.corners_bev(rebuilt[:, :2], rebuilt[:, 3:5], rebuilt[:, 6])[0]
    assert torch.linalg.norm(corners - corner, dim=1).min().item() < 1e-9  # the corner never moves


def test_corner_decoding_defaults_and_checks():
    from cornerpoint3d.models.config import HeatmapHeadConfig

    c3d = HeatmapHeadConfig(type="corner_heatmap")
    assert (c3d.candidates, c3d.vote_radius, c3d.vote_gate, c3d.yaw_from_vector) == ("all", 1, 0.6, 0.75)
    assert HeatmapHeadConfig(type="centre_heatmap").vote_radius == 0
    assert HeatmapHeadConfig(type="corner_heatmap", regression_radius=0).vote_radius == 0
    with pytest.raises(ValueError, match="vote_radius"):
        HeatmapHeadConfig(type="corner_heatmap", vote_radius=2)
    with pytest.raises(ValueError, match="yaw_from_vector"):
        HeatmapHeadConfig(type="centre_heatmap", yaw_from_vector=0.5)
    with pytest.raises(ValueError, match="candidates"):
        HeatmapHeadConfig(type="corner_heatmap", candidates="some")
    with pytest.raises(ValueError, match="vote_gate"):
        HeatmapHeadConfig(type="corner_heatmap", vote_gate=0.0)
    with pytest.raises(ValueError, match="type"):
        HeatmapHeadConfig(type="anchor_heatmap")


def _code_map(h=6, w=6, r=4):
    return torch.zeros(r, h, w), torch.zeros(1, h, w)


def test_vote_codes_averages_keypoint_positions_and_codes_by_heatmap_weight():
    from cornerpoint3d.models.dense_heads.voting import vote_codes

    codes, scores = _code_map()
    # the object's keypoint is at (2.5, 3.25) cells; peak cell (2, 3); a neighbour (3, 3) sees it at 2.7
    codes[0:2, 3, 2] = torch.tensor([0.5, 0.25])
    codes[2:, 3, 2] = torch.tensor([1.0, 10.0])
    codes[0:2, 3, 3] = torch.tensor([-0.3, 0.25])
    codes[2:, 3, 3] = torch.tensor([2.0, 20.0])
    scores[0, 3, 2], scores[0, 3, 3] = 0.75, 0.25
    cells, labels = torch.tensor([[2, 3]]), torch.tensor([0])
    voted = vote_codes(codes, scores, cells, labels, radius=1, gate=0.6)
    # keypoint x: 0.75 * 2.5 + 0.25 * 2.7 = 2.55 -> offset 0.55 from the peak cell
    torch.testing.assert_close(voted[0], torch.tensor([0.55, 0.25, 1.25, 12.5]))
    torch.testing.assert_close(vote_codes(codes, scores, cells, labels, radius=0, gate=0.6)[0],
                               torch.tensor([0.5, 0.25, 1.0, 10.0]))


def test_vote_codes_leaves_out_other_objects_and_the_map_outside():
    from cornerpoint3d.models.dense_heads.voting import vote_codes

    codes, scores = _code_map()
    codes[0:2, 0, 0] = torch.tensor([0.2, 0.2])
    codes[2:, 0, 0] = 1.0
    codes[0:2, 0, 1] = torch.tensor([0.9, 0.2])  # keypoint at x 1.9: 1.7 cells away, another object
    codes[2:, 0, 1] = 5.0
    scores[0, 0, 0], scores[0, 0, 1] = 0.9, 0.9
    voted = vote_codes(codes, scores, torch.tensor([[0, 0]]), torch.tensor([0]), radius=1, gate=0.6)
    torch.testing.assert_close(voted[0], torch.tensor([0.2, 0.2, 1.0, 1.0]))
    # a peak whose heatmap is zero everywhere keeps its own codes
    none = vote_codes(codes, torch.zeros_like(scores), torch.tensor([[0, 0]]), torch.tensor([0]), radius=1, gate=0.6)
    torch.testing.assert_close(none[0], torch.tensor([0.2, 0.2, 1.0, 1.0]))


def test_dense_head_with_voting_decodes_perfect_neighbourhood_outputs_into_the_ground_truth():
    from cornerpoint3d.models.config import HeatmapHeadConfig, PostProcessConfig
    from cornerpoint3d.models.dense_heads.heatmap_head import HeatmapHead
    from cornerpoint3d.models.dense_heads.targets import neighbourhood_targets

    coder = NearestCornerCoder(yaw_from_vector=0.75, nearest_only=False)
    boxes = torch.tensor([[20.0, 5.0, -1.0, 4.5, 1.9, 1.6, 0.4], [50.0, -20.0, -1.2, 4.0, 1.8, 1.5, -2.0]])
    t = build_targets(coder, BEV, [boxes], [torch.tensor([0, 0])], 1, 0.1, 2, 500, torch.device("cpu"))
    r = neighbourhood_targets(t, 1, BEV.width, BEV.height)
    codes = torch.zeros(1, coder.code_size, BEV.height, BEV.width)
    codes[0, :, r.cells[:, 1], r.cells[:, 0]] = r.codes.T
    cfg = HeatmapHeadConfig(type="corner_heatmap", regression_radius=1, vote_radius=1,
                            postprocess=PostProcessConfig(score_threshold=0.99, iou_threshold=0.1))
    head = HeatmapHead(8, 1, cfg, [-10, -50, -10, 80, 50, 10])
    assert head.coder.yaw_from_vector == coder.yaw_from_vector and head.coder.nearest_only == coder.nearest_only
    dets = head.decode({"heatmap": torch.logit(t.heatmap.clamp(1e-6, 1 - 1e-6)), "codes": codes}, BEV)[0]
    order = torch.argsort(dets.boxes[:, 0])
    assert_same_boxes(dets.boxes[order], boxes.double().numpy(), atol=2e-4)
