"""Matched predicted-vs-labelled sizes (metrics.size_gap)."""

import numpy as np
import pytest

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.metrics.size_gap import matched_sizes, size_gap_summary


def _objects(names, xz_lw, score=None):
    n = len(names)
    hwl = np.array([[1.5, w, l] for _, _, l, w in xz_lw]).reshape(-1, 3)
    loc = np.array([[x, 1.6, z] for x, z, _, _ in xz_lw]).reshape(-1, 3)
    return KittiObjects(name=np.array(names, dtype=object), truncated=np.zeros(n), occluded=np.zeros(n, np.int64),
                        alpha=np.zeros(n), bbox=np.tile([0, 0, 50, 50.0], (n, 1)), dimensions=hwl, location=loc,
                        rotation_y=np.zeros(n), score=None if score is None else np.asarray(score, float))


def test_pairs_by_overlap_in_score_order_and_skips_other_classes_and_low_scores():
    gt = _objects(["Car", "Car", "Van"], [(0, 10, 3.9, 1.6), (5, 20, 4.4, 1.7), (-5, 15, 5.0, 1.9)])
    det = _objects(["Car", "Car", "Car", "Car"],
                   [(0.1, 10, 4.8, 2.1),    # on car 0
                    (0.0, 10.2, 4.0, 1.7),  # also on car 0, lower score: unmatched
                    (5, 20, 4.6, 2.0),      # on car 1, but below min_score
                    (-5, 15, 5.0, 1.9)],    # on the van: not the class
                   score=[0.9, 0.8, 0.2, 0.95])
    g, d = matched_sizes([gt], [det], ["Car"], "Car", min_iou=0.25, min_score=0.3)
    np.testing.assert_allclose(g, [[3.9, 1.6, 1.5]])
    np.testing.assert_allclose(d, [[4.8, 2.1, 1.5]])


def test_summary_reports_a_constant_size_predictor_as_uncorrelated():
    rng = np.random.default_rng(0)
    g = np.column_stack([rng.normal(3.9, 0.4, 200), rng.normal(1.6, 0.1, 200), rng.normal(1.5, 0.1, 200)])
    const = np.tile([4.8, 2.1, 1.8], (200, 1)) + rng.normal(0, 1e-3, (200, 3))
    s = size_gap_summary(g, const)
    assert s["pairs"] == 200
    assert s["mean_difference"]["w"] == pytest.approx(0.5, abs=0.03)
    assert abs(s["correlation"]["l"]) < 0.2 and s["predicted"]["w"]["std"] < 0.01
    assert size_gap_summary(g, g)["correlation"]["w"] == pytest.approx(1.0)
    assert size_gap_summary(np.zeros((0, 3)), np.zeros((0, 3))) == {"pairs": 0}
