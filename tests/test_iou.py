"""Exact rotated IoU against shapely, plus symmetry, invariances and degenerate cases."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from cornerpoint3d.geometry.boxes import corners_bev
from cornerpoint3d.geometry.frames import camera_bev_corners
from cornerpoint3d.geometry.iou import (
    bev_intersection_area, bev_iou, convex_intersection_area, iou_3d, iou_3d_lidar,
)


def _shapely_iou(ca, cb):
    pa, pb = Polygon(ca), Polygon(cb)
    inter = pa.intersection(pb).area
    return inter, inter / (pa.area + pb.area - inter)


def _random_bev(rng, n, spread=3.0):
    return np.column_stack([rng.uniform(-spread, spread, n), rng.uniform(-spread, spread, n),
                            rng.uniform(0.3, 5.0, n), rng.uniform(0.3, 3.0, n), rng.uniform(-4, 4, n)])


def test_matches_shapely_on_random_pairs():
    rng = np.random.default_rng(0)
    a, b = _random_bev(rng, 3000), _random_bev(rng, 3000)
    inter = np.diag(bev_intersection_area(a[:300], b[:300]))
    ca, cb = camera_bev_corners(a), camera_bev_corners(b)
    for i in range(300):
        ref_inter, _ = _shapely_iou(ca[i], cb[i])
        assert inter[i] == pytest.approx(ref_inter, abs=1e-9)
    # the remaining pairs through the pairwise IoU, diagonal only
    iou = np.array([bev_iou(a[i], b[i])[0, 0] for i in range(300, 3000)])
    ref = np.array([_shapely_iou(ca[i], cb[i])[1] for i in range(300, 3000)])
    np.testing.assert_allclose(iou, ref, atol=1e-9)
    assert (ref > 0).mean() > 0.3  # the sample really exercises overlaps


def test_pairwise_shape_and_symmetry():
    rng = np.random.default_rng(1)
    a, b = _random_bev(rng, 17), _random_bev(rng, 9)
    m = bev_iou(a, b)
    assert m.shape == (17, 9)
    np.testing.assert_allclose(m, bev_iou(b, a).T, atol=1e-12)
    assert bev_iou(np.zeros((0, 5)), b).shape == (0, 9)
    assert bev_iou(a, np.zeros((0, 5))).shape == (17, 0)


def test_rotation_and_translation_invariance():
    rng = np.random.default_rng(2)
    a, b = _random_bev(rng, 200), _random_bev(rng, 200)
    base = np.diag(bev_iou(a, b))
    theta, t = 0.7, np.array([13.0, -4.0])
    c, s = np.cos(theta), np.sin(theta)

    def move(x):
        y = x.copy()
        # camera corners rotate by R(-ry); rotating the plane by -theta adds theta to ry
        y[:, 0] = c * x[:, 0] + s * x[:, 1] + t[0]
        y[:, 1] = -s * x[:, 0] + c * x[:, 1] + t[1]
        y[:, 4] = x[:, 4] + theta
        return y

    np.testing.assert_allclose(np.diag(bev_iou(move(a), move(b))), base, atol=1e-9)


def test_identical_nested_touching_and_separate():
    box = np.array([[2.0, 10.0, 4.0, 2.0, 0.3]])
    assert bev_iou(box, box)[0, 0] == pytest.approx(1.0, abs=1e-12)
    inner = np.array([[2.0, 10.0, 2.0, 1.0, 0.3]])
    assert bev_iou(box, inner)[0, 0] == pytest.approx(2.0 / 8.0, abs=1e-12)
    assert bev_intersection_area(box, inner)[0, 0] == pytest.approx(2.0, abs=1e-12)
    # axis-aligned boxes sharing an edge (x from 0..4 and 4..8): area 0
    a = np.array([[2.0, 0.0, 4.0, 2.0, 0.0]])
    b = np.array([[6.0, 0.0, 4.0, 2.0, 0.0]])
    assert bev_intersection_area(a, b)[0, 0] == pytest.approx(0.0, abs=1e-12)
    # touching at one corner
    c = np.array([[6.0, 2.0, 4.0, 2.0, 0.0]])
    assert bev_intersection_area(a, c)[0, 0] == pytest.approx(0.0, abs=1e-12)
    far = np.array([[100.0, 0.0, 4.0, 2.0, 0.0]])
    assert bev_iou(a, far)[0, 0] == 0.0
    # identical after a half turn
    flipped = box.copy()
    flipped[0, 4] += np.pi
    assert bev_iou(box, flipped)[0, 0] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("eps", [1e-15, 1e-12, 1e-9, 1e-6, 1e-3])
def test_near_parallel_edges(eps):
    a = np.array([[0.0, 0.0, 4.0, 2.0, 0.0]])
    b = np.array([[0.5, 0.3, 4.0, 2.0, eps]])
    ref_inter, ref = _shapely_iou(camera_bev_corners(a)[0], camera_bev_corners(b)[0])
    assert bev_iou(a, b)[0, 0] == pytest.approx(ref, abs=1e-9)
    # nearly identical boxes
    c = np.array([[0.0, 0.0, 4.0, 2.0, eps]])
    assert bev_iou(a, c)[0, 0] == pytest.approx(_shapely_iou(camera_bev_corners(a)[0],
                                                             camera_bev_corners(c)[0])[1], abs=1e-9)


def test_lidar_frame_matches_shapely_and_mirror():
    rng = np.random.default_rng(3)
    a, b = _random_bev(rng, 200), _random_bev(rng, 200)
    la = np.column_stack([a[:, 0], a[:, 1], np.zeros(200), a[:, 2], a[:, 3], np.ones(200), a[:, 4]])
    lb = np.column_stack([b[:, 0], b[:, 1], np.zeros(200), b[:, 2], b[:, 3], np.ones(200), b[:, 4]])
    ca, cb = corners_bev(la), corners_bev(lb)
    ref = np.array([_shapely_iou(ca[i], cb[i])[1] for i in range(200)])
    np.testing.assert_allclose(np.diag(bev_iou(a, b, frame="lidar")), ref, atol=1e-9)
    # LiDAR 3D IoU with unit heights at the same z equals the BEV IoU
    np.testing.assert_allclose(np.diag(iou_3d_lidar(la, lb)), ref, atol=1e-9)
    with pytest.raises(ValueError):
        bev_iou(a, b, frame="image")


def test_iou_3d_camera_height_convention():
    # (x, y, z, l, h, w, ry): y is the bottom, the box spans [y - h, y]
    a = np.array([[0.0, 1.6, 10.0, 4.0, 1.5, 2.0, 0.0]])
    b = a.copy()
    assert iou_3d(a, b)[0, 0] == pytest.approx(1.0)
    b[0, 1] = 1.6 - 0.75  # raised by half its height: overlap 0.75 of 1.5
    assert iou_3d(a, b)[0, 0] == pytest.approx(0.75 * 8 / (2 * 12 - 0.75 * 8))
    b[0, 1] = 1.6 - 1.5  # stacked on top: touching
    assert iou_3d(a, b)[0, 0] == pytest.approx(0.0)
    c = a.copy()
    c[0, 4] = 3.0  # taller, same bottom: overlap is the smaller box
    assert iou_3d(a, c)[0, 0] == pytest.approx(12 / 24)


def test_convex_intersection_of_general_polygons():
    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    tri = np.array([[1.0, 1.0], [3.0, 1.0], [1.0, 3.0]])
    ref = Polygon(square).intersection(Polygon(tri)).area
    assert convex_intersection_area(square, tri) == pytest.approx(ref)


box_st = st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(0.1, 6), st.floats(0.1, 6),
                   st.floats(-7, 7))


@settings(max_examples=300, deadline=None)
@given(box_st, box_st)
def test_property_iou_bounds_symmetry_and_shapely(a, b):
    a, b = np.array([a]), np.array([b])
    iou = bev_iou(a, b)[0, 0]
    assert 0.0 <= iou <= 1.0 + 1e-12
    assert iou == pytest.approx(bev_iou(b, a)[0, 0], abs=1e-12)
    inter = bev_intersection_area(a, b)[0, 0]
    assert inter <= min(a[0, 2] * a[0, 3], b[0, 2] * b[0, 3]) * (1 + 1e-9) + 1e-12
    ref_inter, _ = _shapely_iou(camera_bev_corners(a)[0], camera_bev_corners(b)[0])
    assert inter == pytest.approx(ref_inter, abs=1e-7 * max(1.0, ref_inter))


def test_kernel_cache_stamp_covers_every_kernel_module():
    from cornerpoint3d.geometry import kernel_cache
    from cornerpoint3d.metrics import matching, similarity

    for rel in kernel_cache.KERNEL_MODULES:
        assert (kernel_cache._PACKAGE / rel).is_file(), rel
    with_kernels = {str(p.relative_to(kernel_cache._PACKAGE)) for p in kernel_cache._PACKAGE.rglob("*.py")
                    if "\n@kernel" in p.read_text()}
    assert with_kernels and with_kernels <= set(kernel_cache.KERNEL_MODULES)
    fp = kernel_cache.kernels_fingerprint()
    for disp in (similarity._pair_tables, matching.precision_curve):
        stamp = getattr(getattr(disp._cache, "_cache_file", None), "_source_stamp", None)
        # either the cross-module stamp is in place, or caching was disabled for safety
        assert stamp is None or stamp[1] == fp
