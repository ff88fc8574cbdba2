"""Centre, heading and size errors of matched detection-label pairs (``metrics.pair_errors``)."""

import numpy as np
import pytest

from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.gcs_analysis import matched_gaps
from cornerpoint3d.metrics.pair_errors import error_summary, pair_errors

from test_kitti_protocol import frame, obj


def _matched(gt_frames, det_frames):
    fs = FrameSet.from_objects([str(i) for i in range(len(gt_frames))], [frame(g) for g in gt_frames],
                               [frame(d, det=True) for d in det_frames])
    m = matched_gaps(fs, "Car", iou_gate=0.5)
    return m, pair_errors(fs, m)


def test_errors_of_pairs_by_hand():
    gt = [[obj("Car", 0, 20, ry=0.1), obj("Car", 10, 40, ry=-3.0)], [obj("Car", -5, 15, l=4.4, w=1.8)]]
    det = [[obj("Car", 10.3, 40.4, ry=3.1, score=0.8),                  # wraps past pi: 0.1832 rad, not 6.1
            obj("Car", 0.0, 20.0, ry=0.1 + np.pi, l=4.2, score=0.9)],   # the same box, facing backwards
           [obj("Car", -5, 15.2, l=4.0, w=1.7, h=1.6, ry=-0.2, score=0.5), obj("Car", 30, 30, score=0.9)]]
    m, e = _matched(gt, det)
    assert m.num_gt == 3 and len(m.gap) == 3
    order = np.argsort(m.gt_index)  # pairs by label: frame 0's two, then frame 1's
    np.testing.assert_allclose(e.centre[order], [0.0, 0.5, 0.2], atol=1e-12)
    np.testing.assert_allclose(e.heading[order], [0.0, 2 * np.pi - 6.1, 0.2], atol=1e-12)
    assert e.flipped[order].tolist() == [True, False, False]
    np.testing.assert_allclose(e.length[order], [0.2, 0.0, -0.4], atol=1e-12)
    np.testing.assert_allclose(e.width[order], [0.0, 0.0, -0.1], atol=1e-12)
    np.testing.assert_allclose(e.height[order], [0.0, 0.0, 0.1], atol=1e-12)
    s = error_summary(e, m.num_gt)
    assert s["pairs"] == 3 and s["matched_share"] == 1.0
    assert s["centre_median"] == 0.2 and s["flipped_share"] == round(1 / 3, 4)
    assert s["heading_median_deg"] == pytest.approx(np.degrees(0.1832), abs=1e-3)
    assert s["length_mean"] == round(-0.2 / 3, 4)


def test_a_quarter_turn_is_the_largest_heading_error():
    gt = [[obj("Car", 0, 20, l=4.0, w=3.9)]]  # nearly square, so a quarter turn still matches
    for turn, folded in ((np.pi / 2, np.pi / 2), (np.pi / 2 + 0.3, np.pi / 2 - 0.3), (-np.pi + 0.2, 0.2)):
        m, e = _matched(gt, [[obj("Car", 0, 20, l=4.0, w=3.9, ry=turn, score=0.9)]])
        assert len(e.heading) == 1 and e.heading[0] == pytest.approx(folded)


def test_no_pair_gives_empty_figures():
    m, e = _matched([[obj("Car", 0, 20)]], [[obj("Car", 30, 20, score=0.9)]])
    s = error_summary(e, m.num_gt)
    assert s["pairs"] == 0 and s["matched_share"] == 0.0 and s["centre_median"] is None
    assert error_summary(e, 0)["matched_share"] is None


def test_errors_along_the_line_of_sight_by_hand():
    """Labels straight ahead (the ray along +z) and on the diagonal; ``w`` is the depth of a car
    lying across the ray (ry = 0: its length along x), ``l`` of one along it (ry = pi / 2)."""
    gt = [[obj("Car", 0, 20)], [obj("Car", 0, 20)], [obj("Car", 0, 20)], [obj("Car", 0, 20, ry=np.pi / 2)],
          [obj("Car", 10, 10)]]
    det = [[obj("Car", 0, 20.2, w=2.0, score=0.9)],             # too deep, near side on the car
           [obj("Car", 0, 20.3, score=0.9)],                    # pushed away whole
           [obj("Car", 0.3, 20, score=0.9)],                    # moved across the ray
           [obj("Car", 0, 19.8, l=4.4, ry=np.pi / 2, score=0.9)],  # too long, centre short: near side 0.4 closer
           [obj("Car", 10.1, 10.1, score=0.9)]]
    m, e = _matched(gt, det)
    order = np.argsort(m.gt_index)
    np.testing.assert_allclose(e.sight_centre[order], [0.2, 0.3, 0.0, -0.2, 0.2 / np.sqrt(2)], atol=1e-9)
    np.testing.assert_allclose(e.near_surface[order], [0.0, 0.3, 0.0, -0.4, 0.2 / np.sqrt(2)], atol=1e-9)
    s = error_summary(e, m.num_gt)
    assert s["sight_centre_median"] == round(0.2 / np.sqrt(2), 4) and s["near_surface_median"] == 0.0
