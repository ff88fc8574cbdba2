"""The evaluator's precision curve (``metrics.matching.precision_curve``) against its definition:
every frame matched again at every score threshold (the devkit's ``eval_class``). The kernel
matches a frame again only where one of its detections that can match or be suppressed becomes
active; these sets have every rule (DontCare areas, ignored and too-small rows, other classes)."""

from __future__ import annotations

import numpy as np
import pytest

from cornerpoint3d.metrics.config import EvalConfig
from cornerpoint3d.metrics.evaluate import curve_of, prepare_evaluation
from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.matching import N_SAMPLE_PTS, _frame_statistics, score_thresholds
from cornerpoint3d.metrics.synthetic import random_set

from test_kitti_protocol import frame, obj


def _by_definition(prep, cls: str, metric: str, level: str) -> np.ndarray:
    ignored_gt, ignored_det = prep.flags[(cls, level)]
    cand = prep.candidates[(cls, metric)]
    n_gt = int(np.count_nonzero(ignored_gt == 0))
    frames = len(prep.gt_start) - 1
    assigned = np.zeros(max(int(np.diff(prep.det_start).max(initial=0)), 1), dtype=bool)
    scores = np.empty(max(len(ignored_gt), 1))
    n = 0
    for f in range(frames):  # the threshold pass: the TP scores
        n += _frame_statistics(f, prep.gt_start, prep.det_start, ignored_gt, prep.dontcare, ignored_det, prep.score,
                               *cand, False, 0.0, assigned, scores, n)[0]
    precision = np.zeros(N_SAMPLE_PTS)
    if n_gt == 0:
        return precision
    for t, threshold in enumerate(score_thresholds(scores[:n], n_gt)):
        tp = fp = 0
        for f in range(frames):
            got = _frame_statistics(f, prep.gt_start, prep.det_start, ignored_gt, prep.dontcare, ignored_det,
                                    prep.score, *cand, True, threshold, assigned, scores, 0)
            tp, fp = tp + got[0], fp + got[1]
        precision[t] = tp / (tp + fp) if tp + fp else 0.0
    return np.maximum.accumulate(precision[::-1])[::-1]


def _compare(gts, dets, config: EvalConfig) -> int:
    """Every curve of the set against its definition; the number not all zero."""
    prep = prepare_evaluation(FrameSet.from_objects([str(i) for i in range(len(gts))], gts, dets), config)
    compared = 0
    for cls in config.classes:
        for metric in config.metrics:
            for level in prep.levels:
                expected = _by_definition(prep, cls, metric, level)
                assert np.array_equal(curve_of(prep, cls, metric, level)[0], expected), (cls, metric, level)
                compared += expected.any()
    return compared


@pytest.mark.parametrize("protocol", ["kitti", "overall"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_precision_curve_is_its_definition(protocol, seed):
    gts, dets = random_set(30, seed=seed)
    assert _compare(gts, dets, EvalConfig(protocol=protocol, classes=("Car", "Pedestrian", "Cyclist"))) >= 10


def test_a_detection_in_a_dontcare_area_is_matched_again_where_it_becomes_active():
    """Detections that match no car but lie in a DontCare area, scoring above and between the
    true positives: their suppression depends on the threshold."""
    dc = obj("DontCare", 3, 30, l=6, w=6, h=3)
    gt = [obj("Car", 0, 20), obj("Car", -6, 25), dc]
    dets = [obj("Car", 0, 20, score=0.5), obj("Car", -6, 25.3, score=0.3), obj("Car", 3, 30, score=0.9),
            obj("Car", 3.5, 30, score=0.4), obj("Car", 15, 40, score=0.6), obj("Car", 12, 35, score=0.2)]
    gts = [frame(gt), frame(gt[:2]), frame([dc])] * 15
    found = [frame(dets, det=True), frame(dets[:2] + dets[4:], det=True), frame(dets[2:], det=True)] * 15
    assert _compare(gts, found, EvalConfig(classes=("Car",), metrics=("bev", "3d"))) >= 2
