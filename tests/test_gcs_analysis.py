"""G_cs distribution of matched pairs and the proportion difference Diff_AB."""

import numpy as np
import pytest

from cornerpoint3d.geometry.closer_surface import closer_surface_gap
from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.gcs_analysis import matched_gaps, proportion_difference
from cornerpoint3d.metrics.synthetic import SynthConfig, random_set
from cornerpoint3d.viz.gcs_plots import plot_gap_histograms, plot_proportion_difference

from test_kitti_protocol import frame, obj


def test_proportion_difference_by_hand():
    a = np.array([0.05, 0.15, 0.15, 0.35, 3.0])
    b = np.array([0.05, 0.05, 0.15, 0.25])
    pd = proportion_difference(a, b, bins=4, interval=(0.0, 0.4))
    np.testing.assert_allclose(pd.edges, [0.0, 0.1, 0.2, 0.3, 0.4])
    np.testing.assert_allclose(pd.p_a, [0.25, 0.5, 0.0, 0.25])  # normalised by the 4 gaps inside I
    np.testing.assert_allclose(pd.p_b, [0.5, 0.25, 0.25, 0.0])
    np.testing.assert_allclose(pd.diff, pd.p_b - pd.p_a)
    assert (pd.n_a, pd.n_b, pd.outside_a, pd.outside_b) == (5, 4, 1, 0)
    pd_all = proportion_difference(a, b, bins=4, interval=(0.0, 0.4), normalize="all")
    np.testing.assert_allclose(pd_all.p_a, [0.2, 0.4, 0.0, 0.2])
    assert proportion_difference(np.zeros(0), b, bins=4, interval=(0, 0.4)).p_a.sum() == 0.0
    with pytest.raises(ValueError):
        proportion_difference(a, b, bins=0)
    with pytest.raises(ValueError):
        proportion_difference(a, b, interval=(1.0, 1.0))


def test_matched_gaps_pick_best_iou_detection_above_gate():
    gt = [obj("Car", 0, 20), obj("Car", 10, 40), obj("Van", -8, 30), obj("Pedestrian", 3, 12, l=0.8, w=0.6)]
    dets = [obj("Car", 0.3, 20, score=0.9), obj("Car", 0.05, 20, score=0.2),  # two candidates for GT 0
            obj("Car", 12, 40, score=0.9),   # IoU 0 with GT 1: no match
            obj("Car", -8, 30, score=0.9),   # on the Van: not a Car GT
            obj("Pedestrian", 3, 12, l=0.8, w=0.6, score=0.9)]  # another class
    fs = FrameSet.from_objects(["0"], [frame(gt)], [frame(dets, det=True)])
    m = matched_gaps(fs, "Car", "paper", iou_gate=0.5)
    assert m.num_gt == 2 and len(m.gap) == 1
    expect = closer_surface_gap(np.array([0.05, 20, 4.0, 1.6, 0.0]), np.array([0.0, 20, 4.0, 1.6, 0.0]))[0, 0]
    assert m.gap[0] == pytest.approx(expect)
    assert m.gt_range[0] == pytest.approx(20.0)
    assert len(matched_gaps(fs, "Car", iou_gate=0.5, min_score=0.5).gap) == 1
    assert len(matched_gaps(fs, "Car", iou_gate=0.99).gap) == 0


def test_better_detector_shifts_distribution_left(tmp_path):
    gts, dets_a = random_set(60, seed=4, cfg=SynthConfig(det_noise=3.0))
    _, dets_b = random_set(60, seed=4, cfg=SynthConfig(det_noise=0.75))
    ids = [str(i) for i in range(60)]
    ga = matched_gaps(FrameSet.from_objects(ids, gts, dets_a), "Car")
    gb = matched_gaps(FrameSet.from_objects(ids, gts, dets_b), "Car")
    assert np.median(gb.gap) < np.median(ga.gap)
    pd = proportion_difference(ga.gap, gb.gap)
    assert pd.diff[:5].sum() > 0 and pd.diff[10:].sum() < 0
    png = tmp_path / "d.png"
    plot_proportion_difference(pd, png, "A", "B")
    assert png.read_bytes()[:4] == b"\x89PNG"
    hist = tmp_path / "h.png"
    plot_gap_histograms([ga.gap, gb.gap], ["A", "B"], hist)
    assert hist.stat().st_size > 1000


def test_proportion_difference_panels_and_json_round_trip(tmp_path):
    from cornerpoint3d.metrics.gcs_analysis import ProportionDifference
    from cornerpoint3d.viz.gcs_plots import plot_proportion_difference_panels

    rng = np.random.default_rng(1)
    pd = proportion_difference(rng.uniform(0, 2, 200), rng.uniform(0, 1, 150))
    back = ProportionDifference.from_json(pd.to_json())
    np.testing.assert_array_equal(back.diff, pd.diff)
    np.testing.assert_array_equal(back.edges, pd.edges)
    assert (back.n_a, back.n_b, back.normalize) == (200, 150, "interval")
    png = tmp_path / "panels.png"
    plot_proportion_difference_panels([(pd, "one"), (back, "two"), (pd, "three"), (pd, "four")], png, columns=3,
                                      title="four panels on a 2 x 3 grid")
    assert png.read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match="no panels"):
        plot_proportion_difference_panels([], png)
    with pytest.raises(ValueError, match="columns"):
        plot_proportion_difference_panels([(pd, "one")], png, columns=0)
