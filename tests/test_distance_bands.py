"""Recall and false positives by distance band (cornerpoint3d.metrics.distance_bands) on hand-made boxes.

A car is 4 m x 1.8 m; a detection shifted by ``d`` metres along the car's length overlaps it at
BEV IoU ``(4 - d) / (4 + d)``: 0.6 at d = 1, 0.82 at d = 0.4, 0.33 at d = 2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.metrics.distance_bands import (BandCount, FrameBoxes, band_index, band_name, false_detections,
                                                  false_positives_by_band, frame_boxes, on_dontcare,
                                                  recall_by_band)
from cornerpoint3d.metrics.greedy_match import greedy_matches

CALIB = Path(__file__).resolve().parent / "data/real/kitti_object_vis/data/object/training/calib/000001.txt"
NO_IMAGE_BOX = (0.0, 0.0, 0.0, 0.0)


def car(x: float, y: float = 0.0) -> list:
    """A 4 x 1.8 x 1.5 m car at (x, y), heading along x."""
    return [x, y, -0.8, 4.0, 1.8, 1.5, 0.0]


def frame(labels, dets, scores, counted=None, dontcare=(), image_boxes=None) -> FrameBoxes:
    labels = np.array(labels, dtype=float).reshape(-1, 7)
    return FrameBoxes(labels=labels, counted=np.ones(len(labels), bool) if counted is None else counted,
                      dontcare=np.array(dontcare, dtype=float).reshape(-1, 4),
                      detections=np.array(dets, dtype=float).reshape(-1, 7), scores=np.array(scores, dtype=float),
                      detection_image_boxes=np.array(image_boxes or [NO_IMAGE_BOX] * len(dets), dtype=float))


def counts(bands) -> list:
    return [(b.count, b.total) for b in bands]


def test_bands_hold_their_low_edge_not_their_high_edge():
    d = [0.0, 19.99, 20.0, 29.9, 30.0, 39.99, 40.0, 250.0, -1.0]
    assert band_index(d).tolist() == [0, 0, 1, 1, 2, 2, 3, 3, -1]
    assert band_index([5.0, 15.0], bands=((10.0, 20.0),)).tolist() == [-1, 0]
    assert [band_name(lo, hi) for lo, hi in ((0, 20), (40, float("inf")))] == ["0-20", "40+"]
    assert BandCount(0, 20, 3, 4).ratio == 0.75 and BandCount(0, 20, 0, 0).ratio is None


def test_greedy_matches_let_the_highest_score_choose_first():
    iou = np.array([[0.6, 0.9], [0.0, 0.95]])
    # detection 1 scores higher: it takes label 1, detection 0 falls back on label 0
    assert greedy_matches(iou, [0.8, 0.9], 0.5).tolist() == [0, 1]
    # detection 0 first: it takes label 1 (its best); detection 1 has nothing left above 0.5
    assert greedy_matches(iou, [0.9, 0.8], 0.5).tolist() == [1, -1]
    assert greedy_matches(iou, [0.9, 0.8], 0.7).tolist() == [1, -1]
    assert greedy_matches(np.array([[0.5]]), [1.0], 0.5).tolist() == [0]  # the threshold is reached: >=
    assert greedy_matches(np.zeros((2, 0)), [1.0, 0.5], 0.5).tolist() == [-1, -1]


def test_recall_by_band_counts_each_labelled_car_in_its_band():
    labels = [car(10), car(25), car(35), car(50), car(15, 6)]
    dets = [car(10), car(26), car(35.4), car(50)]  # exact, IoU 0.6, IoU 0.82, exact
    f = frame(labels, dets, [0.9, 0.8, 0.1, 0.5], counted=np.array([True, True, True, True, False]))
    assert counts(recall_by_band([f], 0.5, 0.3)) == [(1, 1), (1, 1), (0, 1), (1, 1)]
    assert counts(recall_by_band([f], 0.7, 0.3)) == [(1, 1), (0, 1), (0, 1), (1, 1)]
    assert counts(recall_by_band([f], 0.7, 0.0)) == [(1, 1), (0, 1), (1, 1), (1, 1)]  # every detection
    # two frames add up; a frame without detections only adds labels
    empty = frame([car(12), car(45)], [], [])
    assert counts(recall_by_band([f, empty], 0.5, 0.3)) == [(1, 2), (1, 1), (0, 1), (1, 2)]


def test_recall_is_one_to_one():
    # one detection between two cars 1 m apart side by side cannot find both
    labels = [car(10, 0.0), car(10, 0.4)]
    f = frame(labels, [car(10, 0.2)], [0.9])
    assert counts(recall_by_band([f], 0.5))[0] == (1, 2)
    # two detections of one car find it once
    f = frame([car(10)], [car(10), car(10.2)], [0.9, 0.8])
    assert counts(recall_by_band([f], 0.5))[0] == (1, 1)


def test_a_false_positive_matches_no_label_of_any_class_and_lies_on_no_dontcare_area():
    van = [15.0, 6.0, -0.8, 5.0, 2.0, 2.0, 0.0]
    labels = [car(10), van]
    dets = [car(10), car(10.3), [15.0, 6.0, -0.8, 4.0, 1.8, 1.5, 0.0], car(22, -5), car(33, 5), car(36, -6),
            car(12, 8), car(50)]
    scores = [0.9, 0.6, 0.8, 0.7, 0.5, 0.4, 0.2, 0.35]
    image = [NO_IMAGE_BOX, NO_IMAGE_BOX, NO_IMAGE_BOX, NO_IMAGE_BOX,
             (100, 100, 200, 200),   # inside the DontCare area
             (300, 100, 400, 200),   # 40 % on it: still false
             NO_IMAGE_BOX, NO_IMAGE_BOX]
    f = frame(labels, dets, scores, counted=np.array([True, False]), dontcare=[(90, 90, 340, 210)],
              image_boxes=image)
    # the car's second detection (duplicate) and the ones in empty space are false; the one on the
    # van (IoU 0.72, another class) is not; the one below 0.3 is not counted
    assert false_detections(f).tolist() == [False, True, False, True, False, True, False, True]
    assert counts(false_positives_by_band([f])) == [(1, 1), (1, 1), (1, 1), (1, 1)]
    assert counts(false_positives_by_band([f], score_threshold=0.5)) == [(1, 1), (1, 1), (0, 1), (0, 1)]
    assert counts(false_positives_by_band([f], dontcare_overlap=0.3)) == [(1, 1), (1, 1), (0, 1), (1, 1)]
    # per frame: a second frame without detections halves the rate
    bands = false_positives_by_band([f, frame([], [], [])])
    assert [b.ratio for b in bands] == [0.5, 0.5, 0.5, 0.5]


def test_on_dontcare_compares_with_the_detection_box_area():
    dc = [(0, 0, 100, 100)]
    assert on_dontcare([(50, 0, 150, 100), (40, 0, 140, 100), (10, 10, 10, 50)], dc, 0.5).tolist() == \
        [False, True, False]  # exactly half is not more than half; a box of no area is on nothing
    assert on_dontcare([(0, 0, 10, 10)], np.zeros((0, 4)), 0.5).tolist() == [False]


def test_frame_boxes_counts_the_cars_inside_the_model_range():
    calib = KittiCalib.from_file(CALIB)
    lidar = np.array([car(10), car(45), car(20, 3), car(8, -2)])  # the 45 m car lies beyond x 38.4
    cam = calib.lidar_boxes_to_camera(lidar)
    names = np.array(["Car", "Car", "Van", "DontCare"], dtype=object)
    bbox = np.array([[0, 0, 1, 1], [0, 0, 1, 1], [0, 0, 1, 1], [5, 6, 7, 8]], dtype=float)
    labels = KittiObjects(name=names, truncated=np.zeros(4), occluded=np.zeros(4, dtype=np.int64),
                          alpha=np.zeros(4), bbox=bbox, dimensions=cam[:, [4, 5, 3]], location=cam[:, :3],
                          rotation_y=cam[:, 6])
    dets = labels.select(np.array([0, 2]))
    dets = KittiObjects(**{**dets.__dict__, "name": np.array(["Car", "Pedestrian"], dtype=object),
                           "score": np.array([0.9, 0.8])})
    f = frame_boxes(labels, dets, calib, [-38.4, -38.4, -2.0, 38.4, 38.4, 4.0])
    assert f.counted.tolist() == [True, False, False] and f.labels.shape == (3, 7)
    np.testing.assert_allclose(f.labels, lidar[:3], atol=1e-6)
    assert f.dontcare.tolist() == [[5, 6, 7, 8]]
    assert f.scores.tolist() == [0.9] and f.detections.shape == (1, 7)
    assert counts(recall_by_band([f], 0.7)) == [(1, 1), (0, 0), (0, 0), (0, 0)]


def test_frame_boxes_refuses_rows_of_another_shape():
    with pytest.raises(ValueError, match="labels must have shape"):
        FrameBoxes(labels=np.zeros((2, 5)), counted=[True, True], dontcare=np.zeros((0, 4)),
                   detections=np.zeros((0, 7)), scores=[], detection_image_boxes=np.zeros((0, 4)))
    with pytest.raises(ValueError, match="1 detections with 2 scores"):
        frame([], [car(1)], [0.5, 0.4])
