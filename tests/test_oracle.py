"""Where a detector loses AP (``metrics.oracle``): one part of each matched detection replaced by its
label's, and the ceiling of a perfect detector on a small set."""

import numpy as np
import pytest

from cornerpoint3d.metrics.config import EvalConfig
from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.gcs_analysis import matched_gaps
from cornerpoint3d.metrics.oracle import ceiling_aps, labels_as_detections, oracle_aps, with_label_part

from test_kitti_protocol import frame, obj

CONFIG = EvalConfig(classes=("Car",), metrics=("bev", "3d"))


def _set(gt_frames, det_frames) -> FrameSet:
    return FrameSet.from_objects([str(i) for i in range(len(gt_frames))], [frame(g) for g in gt_frames],
                                 [frame(d, det=True) for d in det_frames])


def _cars(n_frames: int = 12, per_frame: int = 4):
    """Labels (Easy cars) and, for each, a detection 0.4 m off across the car, 0.5 m too long and
    turned by 0.05 rad."""
    gt, det = [], []
    for f in range(n_frames):
        gt.append([obj("Car", -9 + 6 * k, 15 + 5 * k) for k in range(per_frame)])
        det.append([obj("Car", -9 + 6 * k, 15 + 5 * k + 0.4, l=4.5, ry=0.05, score=0.9 - 0.01 * k)
                    for k in range(per_frame)])
    return _set(gt, det)


def test_each_part_buys_what_it_breaks():
    fs = _cars()
    out = oracle_aps(fs, CONFIG)
    assert out["matched"] == out["labels"] == 48
    ap = out["ap"]
    assert ap["as_detected"]["bev"] < 5.0  # BEV IoU ~0.55 against 0.7
    assert ap["all"]["bev"] == ap["all"]["3d"] == pytest.approx(100.0)  # 48 labels: every recall point filled
    # the centre alone leaves a 0.5 m longer box turned by 0.05 rad: still matched at 0.7
    assert ap["bev_centre"]["bev"] > 90.0
    assert ap["elevation"]["bev"] == ap["as_detected"]["bev"]  # the bottom's height is not in BEV
    assert ap["size"]["bev"] < 5.0 and ap["heading"]["bev"] < 5.0  # the 0.4 m offset alone breaks the match


def test_with_label_part_changes_only_the_matched_rows_and_columns():
    fs = _set([[obj("Car", 0, 20), obj("Car", 10, 40)]],
              [[obj("Car", 0.4, 20.3, l=4.3, h=1.7, ry=0.1, score=0.8), obj("Car", 30, 30, score=0.9)]])
    m = matched_gaps(fs, "Car", iou_gate=0.3)
    assert len(m.det_index) == 1
    before = fs.det.boxes.copy()
    size = with_label_part(fs, m, "size").det.boxes
    np.testing.assert_array_equal(fs.det.boxes, before)  # the input is left alone
    d = int(m.det_index[0])
    np.testing.assert_allclose(size[d, 3:6], fs.gt.boxes[int(m.gt_index[0]), 3:6])
    np.testing.assert_allclose(size[d, [0, 1, 2, 6]], before[d, [0, 1, 2, 6]])
    np.testing.assert_array_equal(np.delete(size, d, axis=0), np.delete(before, d, axis=0))  # the unmatched one
    centre = with_label_part(fs, m, "bev_centre").det.boxes
    np.testing.assert_allclose(centre[d, [0, 2]], fs.gt.boxes[int(m.gt_index[0]), [0, 2]])
    assert centre[d, 1] == before[d, 1]
    with pytest.raises(ValueError, match="part must be one of"):
        with_label_part(fs, m, "colour")


def test_the_ceiling_of_a_small_set_is_the_devkits_r40():
    """19 labels fill 19 of R40's 40 recall points: a perfect detector scores (19 - 1) / 40."""
    gt = [[obj("Car", -9 + 6 * k, 15 + 5 * k) for k in range(4)] for _ in range(4)]
    gt += [[obj("Car", 0, 20 + 4 * k) for k in range(3)]]
    gt.append([obj("Car", 50, 60), obj("DontCare", -1, -1)])  # one car more, left out through keep below
    fs = _set(gt, [[] for _ in gt])
    assert ceiling_aps(fs, CONFIG)["bev"] == pytest.approx(100 * 19 / 40)  # 20 cars
    keep = np.ones(len(fs.gt.name), dtype=bool)
    keep[-2] = False  # the car at (50, 60)
    assert ceiling_aps(fs, CONFIG, keep=keep)["bev"] == pytest.approx(100 * 18 / 40)
    perfect = labels_as_detections(fs, keep=keep)
    assert perfect.det.num_frames == fs.gt.num_frames and len(perfect.det.name) == 19
    assert (perfect.det.score == 1.0).all() and perfect.det.start[-1] == 19
    with pytest.raises(ValueError, match="one entry per label row"):
        labels_as_detections(fs, keep=keep[:-1])
