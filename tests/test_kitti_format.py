"""Strict KITTI label/result parsing: every bad line names the file and line."""

import numpy as np
import pytest

from cornerpoint3d.data.formats.kitti import (as_written, format_kitti_objects, parse_kitti_lines, read_kitti_file,
                                             write_kitti_file)
from cornerpoint3d.errors import InputError

GOOD = "Car 0.00 0 -1.58 587.01 173.33 614.12 200.12 1.65 1.67 3.64 -0.65 1.71 46.70 -1.59"


def test_read_real_labels(kitti_real_dir):
    objs = read_kitti_file(kitti_real_dir / "label_2" / "000001.txt")
    assert list(objs.name[:3]) == ["Truck", "Car", "Cyclist"]
    assert objs.score is None
    assert objs.camera_boxes().shape == (7, 7)


def test_write_read_round_trip(tmp_path):
    objs = parse_kitti_lines([GOOD + " 0.9", GOOD.replace("Car", "Van") + " 0.5"], "x", require_score=True)
    write_kitti_file(tmp_path / "r.txt", objs)
    again = read_kitti_file(tmp_path / "r.txt", require_score=True)
    np.testing.assert_allclose(again.score, [0.9, 0.5])
    np.testing.assert_allclose(again.location, objs.location)
    assert format_kitti_objects(objs).count("\n") == 2


def test_as_written_is_what_the_file_holds_and_what_eval_sees(tmp_path):
    """`test` evaluates its boxes as written, so that `eval` on its files gives its numbers: a 2D box
    25.004 px tall is above the Moderate minimum height of 25 px in memory, and not in the file (25.00)."""
    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.evaluate import evaluate_frames

    det = parse_kitti_lines([GOOD + " 0.9"], "x", require_score=True)
    det.bbox[0, 1], det.bbox[0, 3] = 100.0, 125.004
    det.location[0] += 3.3e-5
    det.score[0] = 0.12345678
    gt = parse_kitti_lines([GOOD], "y", require_score=False)
    gt.bbox[0] = det.bbox[0]
    write_kitti_file(tmp_path / "d.txt", det)
    again = read_kitti_file(tmp_path / "d.txt", require_score=True)
    written = as_written(det)
    for field in ("truncated", "occluded", "alpha", "bbox", "dimensions", "location", "rotation_y", "score"):
        np.testing.assert_array_equal(getattr(written, field), getattr(again, field), err_msg=field)
    assert as_written(gt).score is None
    cfg = EvalConfig(classes=("Car",))
    in_memory = evaluate_frames([gt], [det], cfg).num_gt["Car"]["moderate"]
    as_files = evaluate_frames([as_written(gt)], [written], cfg).num_gt["Car"]["moderate"]
    assert (in_memory, as_files) == (1, 0)


@pytest.mark.parametrize("line, message", [
    (GOOD, "no score"),
    (GOOD + " 0.5 7", "expected 16 columns"),
    (GOOD.replace("1.65", "abc") + " 0.5", "column 9 \\(h\\) is not a number"),
    (GOOD.replace("46.70", "nan") + " 0.5", "not finite"),
    (GOOD.replace("46.70", "inf") + " 0.5", "not finite"),
    (GOOD.replace("1.67", "-1.67") + " 0.5", "size must be positive"),
    ("3.0 " + GOOD.split(" ", 1)[1] + " 0.5", "class name"),
])
def test_bad_result_lines(line, message):
    with pytest.raises(InputError, match=message) as e:
        parse_kitti_lines([GOOD + " 0.1", line], "res/000007.txt", require_score=True)
    assert str(e.value).startswith("res/000007.txt:2: ")


def test_dontcare_placeholders_allowed():
    line = "DontCare -1 -1 -10 503.89 169.71 590.61 190.13 -1 -1 -1 -1000 -1000 -1000 -10"
    objs = parse_kitti_lines([line], "x", require_score=False)
    assert objs.name[0] == "DontCare"


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_kitti_file(tmp_path / "nope.txt")
