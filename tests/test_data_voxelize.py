"""voxelize against a plain-python reference (and against spconv's PointToVoxel when installed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cornerpoint3d.data.voxelize import Voxels, batch_coords, grid_size, spatial_shape, voxelize


def reference_voxelize(points, voxel_size, point_range, max_points, max_voxels):
    """The documented rule, one point at a time."""
    nx, ny, nz = (int(round((point_range[i + 3] - point_range[i]) / voxel_size[i])) for i in range(3))
    order, members = [], {}
    for p in points:
        idx = [math.floor((np.float32(p[i]) - np.float32(point_range[i])) / np.float32(voxel_size[i]))
               for i in range(3)]
        if not all(0 <= idx[i] < (nx, ny, nz)[i] for i in range(3)):
            continue
        key = (idx[2], idx[1], idx[0])
        if key not in members:
            if len(order) == max_voxels:
                continue
            order.append(key)
            members[key] = []
        if len(members[key]) < max_points:
            members[key].append(p)
    vox = np.zeros((len(order), max_points, points.shape[1]), np.float32)
    for v, key in enumerate(order):
        vox[v, : len(members[key])] = members[key]
    return vox, np.array(order, np.int32).reshape(-1, 3), np.array([len(members[k]) for k in order], np.int32)


def random_points(rng, n, spread=4.0):
    # Clustered points so voxels overflow; some fall outside the range.
    centres = rng.uniform(-spread, spread, (8, 3))
    pts = centres[rng.integers(0, 8, n)] + rng.normal(0, 0.3, (n, 3))
    return np.column_stack([pts, rng.uniform(0, 1, n)]).astype(np.float32)


@pytest.mark.parametrize("seed, max_points, max_voxels", [(0, 5, 10_000), (1, 3, 40), (2, 1, 7), (3, 32, 1)])
def test_matches_reference(seed, max_points, max_voxels):
    rng = np.random.default_rng(seed)
    pts = random_points(rng, 3000)
    vs, pr = (0.4, 0.4, 0.5), (-3.2, -3.2, -2.0, 3.2, 3.2, 2.0)
    got = voxelize(pts, vs, pr, max_points, max_voxels)
    want = reference_voxelize(pts, vs, pr, max_points, max_voxels)
    np.testing.assert_array_equal(got.voxels, want[0])
    np.testing.assert_array_equal(got.coords, want[1])
    np.testing.assert_array_equal(got.num_points, want[2])
    assert got.coords.dtype == np.int32 and got.num_points.dtype == np.int32 and got.voxels.dtype == np.float32
    assert len(got) <= max_voxels and np.all(got.num_points >= 1)


def test_grid_and_bounds():
    pr, vs = (-75.2, -75.2, -2, 75.2, 75.2, 4), (0.1, 0.1, 0.15)
    assert grid_size(pr, vs) == (1504, 1504, 40) and spatial_shape(pr, vs) == (40, 1504, 1504)
    # Points at min are in voxel 0; points past max are outside (exactly at max, float32 rounding decides,
    # as in spconv; the RangeFilter transform drops them first).
    pts = np.array([[-75.2, -75.2, -2.0, 1], [75.25, 0, 0, 1], [0, 0, 4.05, 1], [-75.21, 0, 0, 1], [75.19, 75.19, 3.99, 1]], np.float32)
    v = voxelize(pts, vs, pr, 5, 100)
    assert v.coords.tolist() == [[0, 0, 0], [39, 1503, 1503]]


def test_empty_and_all_outside():
    pr, vs = (0, 0, 0, 1, 1, 1), (0.5, 0.5, 0.5)
    for pts in (np.zeros((0, 4), np.float32), np.full((3, 4), 5.0, np.float32)):
        v = voxelize(pts, vs, pr, 4, 10)
        assert v.voxels.shape == (0, 4, 4) and v.coords.shape == (0, 3) and v.num_points.shape == (0,)


def test_first_points_kept_in_input_order():
    pts = np.array([[0.1, 0.1, 0.1, k] for k in range(6)] + [[0.7, 0.1, 0.1, 9]], np.float32)
    v = voxelize(pts, (0.5, 0.5, 0.5), (0, 0, 0, 1, 1, 1), 4, 10)
    assert v.num_points.tolist() == [4, 1]
    assert v.voxels[0, :, 3].tolist() == [0, 1, 2, 3] and v.voxels[1, 0, 3] == 9
    assert v.coords.tolist() == [[0, 0, 0], [0, 0, 1]]  # (z, y, x), x fastest


def test_batch_coords():
    a = Voxels(np.ones((2, 3, 4), np.float32), np.array([[0, 1, 2], [1, 2, 3]], np.int32), np.array([1, 2], np.int32))
    b = Voxels(np.ones((1, 3, 4), np.float32), np.array([[5, 5, 5]], np.int32), np.array([3], np.int32))
    vox, num, coords = batch_coords([a, b])
    assert vox.shape == (3, 3, 4) and num.tolist() == [1, 2, 3]
    assert coords.tolist() == [[0, 0, 1, 2], [0, 1, 2, 3], [1, 5, 5, 5]] and coords.dtype == np.int32


def test_same_as_spconv_point_to_voxel():
    spconv_utils = pytest.importorskip("spconv.pytorch.utils")
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(5)
    pts = random_points(rng, 20_000, spread=20)
    vs, pr = [0.1, 0.1, 0.15], [-16.0, -16.0, -2.0, 16.0, 16.0, 4.0]
    gen = spconv_utils.PointToVoxel(vsize_xyz=vs, coors_range_xyz=pr, num_point_features=4,
                                   max_num_voxels=3000, max_num_points_per_voxel=5)
    sv, sc, sn = (t.numpy() for t in gen(torch.from_numpy(pts)))
    ours = voxelize(pts, vs, pr, 5, 3000)
    np.testing.assert_array_equal(ours.voxels, sv)
    np.testing.assert_array_equal(ours.coords, sc)
    np.testing.assert_array_equal(ours.num_points, sn)
