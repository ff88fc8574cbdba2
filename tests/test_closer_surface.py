"""G_cs (paper and released definitions) and the CS similarities."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cornerpoint3d.geometry.closer_surface import closer_surface_gap, cs_abs, cs_bev, released_bev_iou
from cornerpoint3d.geometry.frames import camera_bev_corners
from cornerpoint3d.geometry.iou import bev_iou

# (pred, gt, G released, CS-ABS, BEV IoU, CS-BEV): values of the released kernel
# (pcdet/datasets/kitti/kitti_object_eval_python/rotate_iou_1_plus_square{,_cs}.py of Galaxy-ZRX/EdgeHead
# at commit c2c9bb8, run on the CPU under NUMBA_ENABLE_CUDASIM=1; row 4 with its intersection buffer enlarged). IoU and CS-BEV are the kernel's
# own in-kernel overlap; in row 5 that overlap is not the exact IoU (0.8163, shapely agrees) because
# the kernel's point-in-polygon shortcut takes two outside corners as inside.
VECTORS = [
    ((2, 10.5, 4, 2, 0.3), (2, 10, 4, 2, 0.3), 1.1254, 0.4705, 0.5786, 0.2722),
    ((2.5, 10.25, 5, 2.5, 0), (2, 10, 4, 2, 0), 0.0, 1.0, 0.64, 0.64),
    ((2, 10, 4, 2, 0.3 + np.pi), (2, 10, 4, 2, 0.3), 0.0, 1.0, 1.0, 1.0),
    ((2, 10, 4, 2, 0.4), (2, 10, 4, 2, 0.3), 0.5280, 0.6544, 0.8906, 0.5829),
    ((-5.3, 12, 4, 2, 0.2), (-5, 12, 4, 2, 0.2), 0.6536, 0.6047, 0.9421, 0.5697),
]
EXACT_IOU_ROW_5 = 0.8163


@pytest.mark.parametrize("pred,gt,g,abs_,iou,csbev", VECTORS)
def test_released_vectors(pred, gt, g, abs_, iou, csbev):
    p, t = np.array(pred, float), np.array(gt, float)
    gap = closer_surface_gap(p, t, "released")[0, 0]
    assert gap == pytest.approx(g, abs=1e-4)
    assert cs_abs(gap) == pytest.approx(abs_, abs=1e-4)
    i = released_bev_iou(p, t)[0, 0]
    assert i == pytest.approx(iou, abs=1e-4)
    assert cs_bev(i, gap) == pytest.approx(csbev, abs=1e-4)
    exact = bev_iou(p, t)[0, 0]
    assert exact == pytest.approx(EXACT_IOU_ROW_5 if pred[0] == -5.3 else iou, abs=1e-4)


def test_released_overlap_equals_exact_iou_except_where_its_shortcut_misfires():
    rng = np.random.default_rng(1)
    gt = np.column_stack([rng.uniform(-20, 20, 500), rng.uniform(3, 50, 500), rng.uniform(3, 5, 500),
                          rng.uniform(1.5, 2, 500), rng.uniform(-3.2, 3.2, 500)])
    pred = gt + rng.normal(0, [0.4, 0.4, 0.3, 0.2, 0.2], (500, 5))
    rel = np.array([released_bev_iou(pred[i], gt[i])[0, 0] for i in range(500)])
    exact = np.array([bev_iou(pred[i], gt[i])[0, 0] for i in range(500)])
    np.testing.assert_allclose(rel, exact, atol=1e-9)  # generic positions: no coincident coordinates
    np.testing.assert_allclose(np.diag(released_bev_iou(gt[:20], gt[:20])), 1.0, atol=1e-9)
    # same z and ry, a lateral shift: corners share z with the other box's corners -> inflated overlap
    shifted = gt[:100].copy()
    shifted[:, 0] += 0.3
    rel = np.array([released_bev_iou(shifted[i], gt[i])[0, 0] for i in range(100)])
    exact = np.array([bev_iou(shifted[i], gt[i])[0, 0] for i in range(100)])
    assert np.all(rel >= exact - 1e-9) and np.mean(rel > exact + 1e-6) > 0.5


def test_paper_value_of_row_4_and_agreement_elsewhere():
    p, t = np.array([2, 10, 4, 2, 0.4]), np.array([2, 10, 4, 2, 0.3])
    assert closer_surface_gap(p, t, "paper")[0, 0] == pytest.approx(0.5180, abs=1e-4)
    for pred, gt, g, *_ in (VECTORS[0], VECTORS[1], VECTORS[2], VECTORS[4]):
        assert closer_surface_gap(np.array(pred), np.array(gt), "paper")[0, 0] == pytest.approx(g, abs=1e-4)


def _paper_reference(pred, gt):
    """A plain transcription of the paper equation for one pair (no numba)."""
    def order(c):
        d = np.sqrt((c ** 2).sum(1))
        idx = sorted(range(4), key=lambda k: (d[k], k))  # no exact ties in random data
        if abs(c[idx[1], 0]) > abs(c[idx[2], 0]):
            idx[1], idx[2] = idx[2], idx[1]
        return c[idx]

    def dist(v, a, b):
        e = b - a
        return abs(e[0] * (v[1] - a[1]) - e[1] * (v[0] - a[0])) / np.hypot(*e)

    p = order(camera_bev_corners(pred)[0])
    g = order(camera_bev_corners(gt)[0])
    return np.linalg.norm(p[0] - g[0]) + dist(p[1], g[0], g[1]) + dist(p[2], g[0], g[2])


def test_pairwise_matches_per_pair_and_reference():
    rng = np.random.default_rng(0)
    gt = np.column_stack([rng.uniform(-20, 20, 12), rng.uniform(5, 60, 12), rng.uniform(3, 5, 12),
                          rng.uniform(1.5, 2, 12), rng.uniform(-3, 3, 12)])
    pred = gt[rng.integers(0, 12, 15)] + rng.normal(0, 0.3, (15, 5))
    for definition in ("paper", "released"):
        m = closer_surface_gap(pred, gt, definition)
        assert m.shape == (15, 12)
        for i in range(15):
            for j in range(12):
                assert m[i, j] == pytest.approx(closer_surface_gap(pred[i], gt[j], definition)[0, 0])
    m = closer_surface_gap(pred, gt, "paper")
    for i in range(15):
        for j in range(12):
            assert m[i, j] == pytest.approx(_paper_reference(pred[i:i + 1], gt[j:j + 1]), abs=1e-9)


def _released_reference(pred, gt, bug=True):
    """Plain transcription of the released kernel's G (GT vertices to prediction lines)."""
    def order(c):
        d = list((c ** 2).sum(1))
        idx = [0, 1, 2, 3]
        for i in range(4):
            for j in range(i + 1, 4):
                if d[i] > d[j]:
                    d[i], d[j] = d[j], d[i]
                    idx[i], idx[j] = idx[j], idx[i]
        if bug:
            swap = c[1, 0] ** 2 > c[2, 0] ** 2
        else:
            swap = abs(c[idx[1], 0]) > abs(c[idx[2], 0])
        if swap:
            idx[1], idx[2] = idx[2], idx[1]
        return c[idx]

    def dist(v, a, b):
        e = b - a
        return abs(e[0] * (v[1] - a[1]) - e[1] * (v[0] - a[0])) / np.hypot(*e)

    g = order(camera_bev_corners(gt)[0])
    p = order(camera_bev_corners(pred)[0])
    d1 = min(np.linalg.norm(g[0] - p[k]) for k in range(3))
    d2 = min(dist(g[1], p[0], p[1]), dist(g[1], p[2], p[3]))
    d3 = min(dist(g[2], p[0], p[2]), dist(g[2], p[1], p[3]))
    return d1 + d2 + d3


def test_released_matches_transcription_including_tie_break_bug():
    rng = np.random.default_rng(5)
    gt = np.column_stack([rng.uniform(-20, 20, 400), rng.uniform(3, 50, 400), rng.uniform(3, 5, 400),
                          rng.uniform(1.5, 2, 400), rng.uniform(-3.2, 3.2, 400)])
    pred = gt + rng.normal(0, [0.4, 0.4, 0.3, 0.2, 0.2], (400, 5))
    ours = np.array([closer_surface_gap(pred[i], gt[i], "released")[0, 0] for i in range(400)])
    ref_bug = np.array([_released_reference(pred[i:i + 1], gt[i:i + 1]) for i in range(400)])
    ref_fixed = np.array([_released_reference(pred[i:i + 1], gt[i:i + 1], bug=False) for i in range(400)])
    np.testing.assert_allclose(ours, ref_bug, atol=1e-9)
    assert np.mean(np.abs(ref_bug - ref_fixed) > 1e-6) > 0.05  # the bug changes a real share of pairs


def test_paper_tie_break_is_deterministic_for_symmetric_boxes():
    # centred on x = 0 with ry = 0: the two near corners are equidistant (up to rounding) and tie to the
    # lower corner index in both boxes. GT corners (x = +-0.8, z = 18 / 22); V1 = (-0.8, 18),
    # V2 = (0.8, 18), V3 = (-0.8, 22). A forward shift of 0.3 m: |dV1| 0.3 + V2 off the front edge
    # line 0.3 + V3 on the side line 0 = 0.6, whatever the rounding of the shift or the angle.
    gt = np.array([0.0, 20.0, 1.6, 4.0, 0.0])   # l along x_cam, w along z_cam
    for dz, dry in ((0.3, 0.0), (0.3 + 1e-12, 0.0), (0.3 - 1e-12, 0.0), (0.3, 1e-13), (0.3, -1e-13)):
        pred = gt + np.array([0.0, dz, 0.0, 0.0, dry])
        assert closer_surface_gap(pred, gt, "paper")[0, 0] == pytest.approx(0.6, abs=1e-9)


def test_similarities_and_alpha():
    gap = np.array([0.0, 0.5, 2.0])
    np.testing.assert_allclose(cs_abs(gap), [1.0, 1 / 1.5, 1 / 3.0])
    np.testing.assert_allclose(cs_abs(gap, alpha=2.0), [1.0, 0.5, 0.2])
    np.testing.assert_allclose(cs_abs(gap, alpha=0.0), [1.0, 1.0, 1.0])
    np.testing.assert_allclose(cs_bev(np.array([0.8, 0.8, 0.8]), gap), 0.8 * cs_abs(gap))
    with pytest.raises(ValueError):
        closer_surface_gap(np.zeros((1, 5)) + 1, np.zeros((1, 5)) + 1, "other")


box_st = st.tuples(st.floats(-30, 30), st.floats(2, 60), st.floats(0.5, 6), st.floats(0.5, 3),
                   st.floats(-4, 4))


@settings(max_examples=200, deadline=None)
@given(box_st, st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-0.3, 0.3)))
def test_property_gap_non_negative_zero_on_identity(gt, noise):
    g = np.array([gt])
    for definition in ("paper", "released"):
        assert closer_surface_gap(g, g, definition)[0, 0] == pytest.approx(0.0, abs=1e-9)
        p = g.copy()
        p[0, 0] += noise[0]
        p[0, 1] += noise[1]
        p[0, 4] += noise[2]
        val = closer_surface_gap(p, g, definition)[0, 0]
        assert np.isfinite(val) and val >= 0.0
