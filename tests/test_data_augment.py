"""Flip/rotate/scale, ROS and SN on boxes and the points inside them."""

from __future__ import annotations

import numpy as np
import pytest

from cornerpoint3d.data.augment import (RandomFlip, RandomRotation, RandomScaling, flip_frame, rotate_frame,
                                        scale_frame)
from cornerpoint3d.data.bev_overlap import bev_overlap_matrix
from cornerpoint3d.data.domain import DomainInfo
from cornerpoint3d.data.object_resize import (ST3D_SN_DELTAS, RandomObjectScaling, StatisticalNormalization,
                                              size_delta_between)
from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.geometry.boxes import corners_bev, points_in_boxes, to_local

from data_fixtures import count_in_boxes, domain_dict


def scene(seed: int = 0, n_bg: int = 3000) -> FrameSample:
    """Three separated boxes filled with points, plus ground/background points."""
    rng = np.random.default_rng(seed)
    boxes = np.array([[10.0, 3.0, 0.8, 4.6, 2.0, 1.6, 0.4], [-8.0, -5.0, 0.9, 4.2, 1.9, 1.8, 2.5],
                      [20.0, -10.0, 0.9, 0.8, 0.7, 1.8, -1.0]])
    pts = []
    for b in boxes:
        local = rng.uniform(-0.49, 0.49, (300, 3)) * b[3:6]
        c, s = np.cos(b[6]), np.sin(b[6])
        pts.append(np.column_stack([local[:, 0] * c - local[:, 1] * s + b[0], local[:, 0] * s + local[:, 1] * c + b[1],
                                    local[:, 2] + b[2]]))
    bg = np.column_stack([rng.uniform(-30, 30, (n_bg, 2)), rng.uniform(-0.05, 0.05, n_bg)])
    # Background points hugging the first box so that enlarging it must remove some.
    hug = np.column_stack([rng.uniform(-0.6, 0.6, (200, 2)) * [boxes[0, 3], boxes[0, 4]], rng.uniform(0.05, 1.5, 200)])
    c, s = np.cos(boxes[0, 6]), np.sin(boxes[0, 6])
    hug = np.column_stack([hug[:, 0] * c - hug[:, 1] * s + boxes[0, 0], hug[:, 0] * s + hug[:, 1] * c + boxes[0, 1],
                           hug[:, 2]])
    hug = hug[~points_in_boxes(hug, boxes[:1])[:, 0]]
    xyz = np.concatenate(pts + [bg, hug])
    feats = rng.uniform(0, 1, (len(xyz), 1))
    return FrameSample("s", np.column_stack([xyz, feats]).astype(np.float32), boxes,
                       np.array(["Car", "Car", "Pedestrian"], dtype=object))


def assert_same_local_points(a: FrameSample, b: FrameSample, atol=1e-4):
    """Each box's points, in the box frame (sorted), agree between a and b (a rigid motion)."""
    for k in range(len(a.gt_boxes)):
        pa = to_local(a.points[points_in_boxes(a.points, a.gt_boxes[k:k + 1])[:, 0]], a.gt_boxes[k])
        pb = to_local(b.points[points_in_boxes(b.points, b.gt_boxes[k:k + 1])[:, 0]], b.gt_boxes[k])
        assert len(pa) == len(pb)
        np.testing.assert_allclose(np.sort(pa, axis=0), np.sort(pb, axis=0), atol=atol)


@pytest.mark.parametrize("op", [lambda s: flip_frame(s, "x"), lambda s: flip_frame(s, "y"),
                                lambda s: rotate_frame(s, 0.7), lambda s: rotate_frame(s, -3.0)])
def test_rigid_global_transforms_keep_points_in_boxes(op):
    s = scene()
    out = op(s)
    np.testing.assert_array_equal(count_in_boxes(out.points, out.gt_boxes), count_in_boxes(s.points, s.gt_boxes))
    np.testing.assert_array_equal(out.points[:, 3], s.points[:, 3])  # features untouched
    assert np.all((out.gt_boxes[:, 6] >= -np.pi) & (out.gt_boxes[:, 6] < np.pi))
    np.testing.assert_allclose(out.gt_boxes[:, 3:6], s.gt_boxes[:, 3:6])
    # Corners move like the points (flip mirrors their order, so compare as sets).
    pts = corners_bev(s.gt_boxes).reshape(-1, 2)
    moved = op(FrameSample("c", np.column_stack([pts, np.zeros((len(pts), 2))]).astype(np.float32))).points[:, :2]
    got = corners_bev(out.gt_boxes).reshape(len(s.gt_boxes), 4, 2)
    for k in range(len(s.gt_boxes)):
        d = np.linalg.norm(got[k][:, None] - moved.reshape(-1, 4, 2)[k][None], axis=-1)
        assert np.all(d.min(axis=1) < 1e-4)


def test_flip_twice_is_identity_and_scale():
    s = scene()
    back = flip_frame(flip_frame(s, "y"), "y")
    np.testing.assert_allclose(back.gt_boxes, s.gt_boxes, atol=1e-12)
    out = scale_frame(s, 1.04)
    np.testing.assert_allclose(out.gt_boxes[:, :6], s.gt_boxes[:, :6] * 1.04)
    np.testing.assert_array_equal(count_in_boxes(out.points, out.gt_boxes), count_in_boxes(s.points, s.gt_boxes))


def test_random_global_augmentations_are_seeded():
    s = scene()
    for aug in (RandomFlip(), RandomRotation(), RandomScaling()):
        a = aug(s, np.random.default_rng(3))
        b = aug(s, np.random.default_rng(3))
        np.testing.assert_array_equal(a.gt_boxes, b.gt_boxes)
    angles = [RandomRotation((-0.1, 0.2))(s, np.random.default_rng(i)).gt_boxes[0, 6] - s.gt_boxes[0, 6]
              for i in range(50)]
    assert min(angles) >= -0.1 and max(angles) <= 0.2
    flipped = [RandomFlip(True, False)(s, np.random.default_rng(i)).gt_boxes[0, 1] < 0 for i in range(200)]
    assert 60 < sum(flipped) < 140


def test_bev_overlap_matches_shapely():
    shapely = pytest.importorskip("shapely.geometry")
    rng = np.random.default_rng(0)
    a = np.column_stack([rng.uniform(-4, 4, (60, 2)), np.zeros(60), rng.uniform(0.5, 4, (60, 2)),
                         np.ones(60), rng.uniform(-np.pi, np.pi, 60)])
    m = bev_overlap_matrix(a, a)
    polys = [shapely.Polygon(c) for c in corners_bev(a)]
    for i in range(60):
        for j in range(60):
            area = polys[i].intersection(polys[j]).area
            if area > 1e-6 or area == 0.0:
                assert m[i, j] == (area > 0), (i, j, area)
    # Touching boxes do not overlap.
    touch = np.array([[0, 0, 0, 2, 2, 1, 0], [2, 0, 0, 2, 2, 1, 0]], float)
    assert not bev_overlap_matrix(touch[:1], touch[1:])[0, 0]


@pytest.mark.parametrize("scale_range", [(0.75, 0.95), (1.05, 1.2)])
def test_ros_scales_boxes_and_their_points(scale_range):
    s = scene()
    out = RandomObjectScaling(scale_range)(s, np.random.default_rng(1))
    ratio = out.gt_boxes[:, 3:6] / s.gt_boxes[:, 3:6]
    # One factor for l, w, h per box, inside the range; yaw/xy unchanged; bottom kept.
    assert np.allclose(ratio, ratio[:, :1]) and np.all((ratio >= scale_range[0]) & (ratio <= scale_range[1]))
    np.testing.assert_allclose(out.gt_boxes[:, [0, 1, 6]], s.gt_boxes[:, [0, 1, 6]])
    np.testing.assert_allclose(out.gt_boxes[:, 2] - out.gt_boxes[:, 5] / 2, s.gt_boxes[:, 2] - s.gt_boxes[:, 5] / 2)
    # Each box holds the same number of points as before (its own, scaled); nothing else.
    np.testing.assert_array_equal(count_in_boxes(out.points, out.gt_boxes), count_in_boxes(s.points, s.gt_boxes))
    for k in range(3):
        before = to_local(s.points[points_in_boxes(s.points, s.gt_boxes[k:k + 1])[:, 0]], s.gt_boxes[k])
        after = to_local(out.points[points_in_boxes(out.points, out.gt_boxes[k:k + 1])[:, 0]], out.gt_boxes[k])
        np.testing.assert_allclose(np.sort(after, 0), np.sort(before * ratio[k, 0], 0), atol=1e-4)
    if scale_range[0] > 1:
        assert len(out.points) < len(s.points)  # covered background removed
    else:
        assert len(out.points) == len(s.points)


def test_ros_never_creates_overlap_and_skips_blocked_boxes():
    # Two boxes almost touching side by side: enlarging either one would overlap the other.
    boxes = np.array([[0, 0, 0.8, 4, 2, 1.6, 0], [0, 2.01, 0.8, 4, 2, 1.6, 0]])
    s = FrameSample("t", np.zeros((0, 4), np.float32), boxes, np.array(["Car", "Car"], dtype=object))
    out = RandomObjectScaling((1.1, 1.3))(s, np.random.default_rng(0))
    np.testing.assert_array_equal(out.gt_boxes, boxes)
    out = RandomObjectScaling((0.9, 1.3), num_candidates=50)(s, np.random.default_rng(0))
    assert not bev_overlap_matrix(out.gt_boxes[:1], out.gt_boxes[1:])[0, 0]
    assert np.all(out.gt_boxes[:, 3] / boxes[:, 3] <= 1.01 + 1e-9)  # the 1 cm gap caps growth at 1 %


def test_ros_class_filter_and_seed():
    s = scene()
    out = RandomObjectScaling((0.8, 0.9), classes=("Pedestrian",))(s, np.random.default_rng(0))
    np.testing.assert_array_equal(out.gt_boxes[:2], s.gt_boxes[:2])
    assert out.gt_boxes[2, 3] < s.gt_boxes[2, 3]
    a = RandomObjectScaling()(s, np.random.default_rng(5))
    b = RandomObjectScaling()(s, np.random.default_rng(5))
    np.testing.assert_array_equal(a.points, b.points)


def test_sn_shrinks_per_axis_and_drops_non_positive():
    s = scene()
    delta = {"Car": (-0.91, -0.49, -0.26), "Pedestrian": (-0.8, -0.1, 0.0)}  # pedestrian length -> 0: dropped
    out = StatisticalNormalization(delta)(s, np.random.default_rng(0))
    assert list(out.gt_names) == ["Car", "Car"]
    np.testing.assert_allclose(out.gt_boxes[:, 3:6], s.gt_boxes[:2, 3:6] + delta["Car"])
    np.testing.assert_allclose(out.gt_boxes[:, 2] - out.gt_boxes[:, 5] / 2, s.gt_boxes[:2, 2] - s.gt_boxes[:2, 5] / 2)
    np.testing.assert_array_equal(count_in_boxes(out.points, out.gt_boxes), count_in_boxes(s.points, s.gt_boxes[:2]))
    assert len(out.points) == len(s.points)
    k = 0
    before = to_local(s.points[points_in_boxes(s.points, s.gt_boxes[k:k + 1])[:, 0]], s.gt_boxes[k])
    after = to_local(out.points[points_in_boxes(out.points, out.gt_boxes[k:k + 1])[:, 0]], out.gt_boxes[k])
    factors = out.gt_boxes[k, 3:6] / s.gt_boxes[k, 3:6]
    np.testing.assert_allclose(np.sort(after, 0), np.sort(before * factors, 0), atol=1e-4)


def test_sn_enlarging_removes_covered_background():
    s = scene()
    out = StatisticalNormalization({"Car": (0.9, 0.5, 0.2)})(s, np.random.default_rng(0))
    np.testing.assert_array_equal(count_in_boxes(out.points, out.gt_boxes), count_in_boxes(s.points, s.gt_boxes))
    assert len(out.points) < len(s.points)


def test_sn_delta_from_domain_stats_and_st3d_table():
    src = DomainInfo.from_dict(domain_dict(size_stats={"Car": {"mean": [4.8, 2.1, 1.8], "std": [1, 1, 1]}}))
    tgt = DomainInfo.from_dict(domain_dict(size_stats={"Car": {"mean": [3.9, 1.6, 1.5], "std": [1, 1, 1]},
                                                       "Pedestrian": {"mean": [0.8, 0.6, 1.7], "std": [1, 1, 1]}}))
    d = size_delta_between(src, tgt)
    assert list(d) == ["Car"] and np.allclose(d["Car"], (-0.9, -0.5, -0.3))
    # ST3D's W->K and N->K car deltas imply Waymo and nuScenes means 0.16/0.15/0.06 apart (W->N).
    wk, nk = np.array(ST3D_SN_DELTAS["waymo->kitti"]["Car"]), np.array(ST3D_SN_DELTAS["nuscenes->kitti"]["Car"])
    np.testing.assert_allclose(wk - nk, ST3D_SN_DELTAS["waymo->nuscenes"]["Car"], atol=1e-9)


def _resize_over_whole_frame(points, box, factors, remove_covered_background):
    """The definition of resize_object, tested over every point of the frame (the reference)."""
    from cornerpoint3d.geometry.boxes import from_local

    inside = points_in_boxes(points, box[None])[:, 0]
    new_box = box.astype(np.float64).copy()
    new_box[3:6] = box[3:6] * factors
    new_box[2] = box[2] + (new_box[5] - box[5]) / 2
    out = points.copy()
    out[inside, :3] = from_local(to_local(points[inside], box) * factors, new_box).astype(np.float32)
    if remove_covered_background:
        out = out[~(points_in_boxes(out, new_box[None])[:, 0] & ~inside)]
    return out, new_box


@pytest.mark.parametrize("seed", range(4))
def test_resizing_tests_only_nearby_points_yet_equals_the_whole_frame_test(seed):
    """resize_object runs the exact point test on a window around the box only: the same points
    move and go as with the test over the whole frame, also for long boxes, overlapping boxes
    (SN may enlarge a box into its neighbour) and points on the window's edge."""
    from cornerpoint3d.data.object_resize import resize_object

    rng = np.random.default_rng(seed)
    s = scene(seed, n_bg=20000)
    boxes = np.concatenate([s.gt_boxes, [[10.5, 4.0, 0.8, 12.0, 2.5, 3.0, 1.2]]])  # a bus over the first car
    points = s.points
    ref = points.copy()
    for i, box in enumerate(boxes):
        factors = rng.uniform(0.6, 1.5, 3)
        grow = bool(factors.max() > 1)
        points, got_box = resize_object(points, box, factors, grow, in_place=i > 0)
        ref, ref_box = _resize_over_whole_frame(ref, box, factors, grow)
        np.testing.assert_array_equal(points, ref)
        np.testing.assert_array_equal(got_box, ref_box)
    assert not np.shares_memory(points, s.points)  # the caller's frame is never changed


@pytest.mark.parametrize("angle", [0.7, -3.0, 1e-3])
def test_rotation_and_scaling_give_numpys_numbers(angle):
    """The compiled rotation and scaling compute each point as numpy's float64 expression stored
    in float32 would (the training data's numbers do not depend on the implementation)."""
    s = scene(3, n_bg=5000)
    got = rotate_frame(s, angle).points
    xy = s.points[:, :2].astype(np.float64)
    want = s.points.copy()
    want[:, 0] = xy[:, 0] * np.cos(angle) - xy[:, 1] * np.sin(angle)
    want[:, 1] = xy[:, 0] * np.sin(angle) + xy[:, 1] * np.cos(angle)
    np.testing.assert_array_equal(got, want)
    factor = 1.0 + angle / 10
    want = s.points.copy()
    want[:, :3] *= np.float32(factor)
    np.testing.assert_array_equal(scale_frame(s, factor).points, want)
