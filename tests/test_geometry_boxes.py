"""The box convention, corners, nearest corner and points-in-box."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from cornerpoint3d.geometry.boxes import (
    as_boxes, corners_3d, corners_bev, from_local, nearest_corner, nearest_corner_index,
    count_points_in_boxes, points_in_boxes, to_local, wrap_angle,
)


def test_corner_order_is_fl_rl_rr_fr_counter_clockwise():
    box = np.array([10.0, 2.0, 0.0, 4.0, 2.0, 1.5, 0.0])
    c = corners_bev(box)[0]
    np.testing.assert_allclose(c, [[12, 3], [8, 3], [8, 1], [12, 1]])
    # shoelace area is positive for counter-clockwise order
    x, y = c[:, 0], c[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(8.0)


def test_yaw_is_counter_clockwise_from_x():
    box = np.array([0.0, 0.0, 0.0, 4.0, 2.0, 1.5, np.pi / 2])
    c = corners_bev(box)[0]
    # heading +y: the front-left corner is at (-w/2, +l/2)
    np.testing.assert_allclose(c[0], [-1.0, 2.0], atol=1e-12)


def test_corners_3d_bottom_then_top():
    box = np.array([0.0, 0.0, 1.0, 4.0, 2.0, 2.0, 0.3])
    c = corners_3d(box)[0]
    np.testing.assert_allclose(c[:4, 2], 0.0)
    np.testing.assert_allclose(c[4:, 2], 2.0)
    np.testing.assert_allclose(c[:4, :2], c[4:, :2])


def test_nearest_corner_simple_cases():
    # box ahead-left of the sensor: nearest corner is rear-right
    box = np.array([10.0, 5.0, 0.0, 4.0, 2.0, 1.5, 0.0])
    assert nearest_corner_index(box)[0] == 2
    np.testing.assert_allclose(nearest_corner(box)[0], [8.0, 4.0])
    # box behind-right, heading +x: nearest corner is front-left
    box = np.array([-10.0, -5.0, 0.0, 4.0, 2.0, 1.5, 0.0])
    assert nearest_corner_index(box)[0] == 0


def test_nearest_corner_tie_goes_to_lowest_index():
    # straight ahead, side-on: rear-left and rear-right equidistant -> index 1 (rear-left)
    box = np.array([10.0, 0.0, 0.0, 4.0, 2.0, 1.5, 0.0])
    assert nearest_corner_index(box)[0] == 1
    # tiny float noise does not flip the decision
    box[1] = 1e-9
    assert nearest_corner_index(box)[0] == 1


@settings(max_examples=200, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(1, 6), st.floats(0.5, 3), st.floats(-7, 7),
       st.floats(-20, 20), st.floats(-20, 20))
def test_nearest_corner_is_nearest_and_frame_consistent(x, y, l, w, yaw, ox, oy):
    box = np.array([x, y, 0.0, l, w, 1.5, yaw])
    c = corners_bev(box)[0]
    i = nearest_corner_index(box, origin=(ox, oy))[0]
    d = np.linalg.norm(c - [ox, oy], axis=1)
    assert d[i] <= d.min() + 1e-6
    # translating boxes and origin together does not change the choice
    moved = box.copy()
    moved[:2] += [3.0, -2.0]
    assert nearest_corner_index(moved, origin=(ox + 3.0, oy - 2.0))[0] == i or abs(np.sort(d)[1] - d.min()) < 1e-5


def test_points_in_boxes_and_local_frame_round_trip():
    rng = np.random.default_rng(0)
    box = np.array([5.0, -3.0, 0.5, 4.0, 2.0, 1.5, 0.7])
    local = rng.uniform(-0.49, 0.49, size=(200, 3)) * [4.0, 2.0, 1.5]
    pts = from_local(local, box)
    np.testing.assert_allclose(to_local(pts, box), local, atol=1e-12)
    assert points_in_boxes(pts, box).all()
    outside = from_local(local + [4.0, 0, 0], box)
    assert not points_in_boxes(outside, box).any()


def _points_in_boxes_by_broadcast(points, boxes, margin=0.0):
    """The definition, box by box over every point in numpy float64."""
    p = np.asarray(points, dtype=np.float64)[:, :3]
    out = np.zeros((len(p), len(boxes)), bool)
    for j, (x, y, z, length, width, height, yaw) in enumerate(np.asarray(boxes, dtype=np.float64)):
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy, dz = p[:, 0] - x, p[:, 1] - y, p[:, 2] - z
        out[:, j] = ((np.abs(dz) <= height / 2 + margin) & (np.abs(dx * c + dy * s) <= length / 2 + margin)
                     & (np.abs(-dx * s + dy * c) <= width / 2 + margin))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_points_in_boxes_equals_the_full_scan(seed):
    """The binned kernel tests only points near each box: the mask must be the full scan's,
    points on the faces, far boxes, long boxes, NaN points and a NaN box included."""
    rng = np.random.default_rng(seed)
    n_boxes = int(rng.integers(1, 40))
    boxes = np.column_stack([rng.uniform(-70, 70, (n_boxes, 2)), rng.uniform(-1, 1, n_boxes),
                             rng.uniform(0.5, 20, n_boxes), rng.uniform(0.5, 4, n_boxes), rng.uniform(1, 3, n_boxes),
                             rng.uniform(-4, 4, n_boxes)])
    near = boxes[rng.integers(0, n_boxes, 2000)]
    local = rng.uniform(-0.5, 0.5, (2000, 3)) * near[:, 3:6] * rng.choice([0.9, 1.0, 1.1], (2000, 1))
    on_faces = np.concatenate([from_local(local[i:i + 1], near[i]) for i in range(2000)])
    points = np.concatenate([rng.uniform(-80, 80, (int(rng.integers(0, 30000)), 3)), on_faces]).astype(np.float32)
    if seed % 2:
        points[::53, rng.integers(0, 3)] = np.nan
        boxes[0, 0] = np.nan
    margin = float(rng.choice([0.0, 0.25]))
    expected = _points_in_boxes_by_broadcast(points, boxes, margin)
    np.testing.assert_array_equal(points_in_boxes(points, boxes, margin), expected)
    np.testing.assert_array_equal(count_points_in_boxes(points, boxes, margin), expected.sum(0))
    # counting up to a threshold only: the same answer to "at least k points?"
    k = int(rng.integers(1, 6))
    capped = count_points_in_boxes(points, boxes, margin, at_most=k)
    np.testing.assert_array_equal(np.minimum(capped, k), np.minimum(expected.sum(0), k))
    np.testing.assert_array_equal(points_in_boxes(points.astype(np.float64), boxes, margin), expected)


def test_as_boxes_rejects_bad_shapes_and_wrap_angle():
    with pytest.raises(ValueError):
        as_boxes(np.zeros((3, 6)))
    a = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi + 0.1]))
    assert np.all(a >= -np.pi) and np.all(a < np.pi)
