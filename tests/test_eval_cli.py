"""``cornerpoint3d eval`` and ``eval compare``: outputs, JSON shape, bad input, no torch."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cornerpoint3d.commands.main import main

EXAMPLE = Path(__file__).resolve().parents[1] / "src" / "cornerpoint3d" / "examples" / "kitti_small"
LEVELS = {"kitti": ["easy", "moderate", "hard"], "overall": ["overall", "0-30m", "30-50m", "50m+"]}


def run_cli(*args):
    return main(["eval", *map(str, args)])


@pytest.mark.parametrize("protocol", ["kitti", "overall"])
def test_eval_writes_json_of_the_agreed_shape(tmp_path, capsys, protocol):
    out = tmp_path / "r.json"
    md = tmp_path / "r.md"
    rc = run_cli("--gt", EXAMPLE / "label_2", "--pred", EXAMPLE / "pred_a", "--split", EXAMPLE / "val.txt",
                 "--protocol", protocol, "--json", out, "--markdown", md)
    assert rc == 0
    printed = capsys.readouterr().out
    assert "AP_CS-ABS" in printed and "Car" in printed
    js = json.loads(out.read_text())
    assert js["protocol"] == protocol and js["cs_definition"] == "paper" and js["alpha"] == 1.0
    assert set(js["results"]) == {"Car", "Pedestrian", "Cyclist"}
    for cls, per_metric in js["results"].items():
        assert set(per_metric) == {"bev", "3d", "cs_bev", "cs_abs"}
        for m, per_sampling in per_metric.items():
            assert set(per_sampling) == {"R40", "R11"}
            for s, per_level in per_sampling.items():
                assert list(per_level) == LEVELS[protocol]
                assert all(0.0 <= v <= 100.0 for v in per_level.values())
    assert js["thresholds"]["Car"] == {"bev": 0.7, "3d": 0.7, "cs_bev": 0.5, "cs_abs": 0.7}
    assert js["thresholds"]["Pedestrian"]["bev"] == 0.5
    assert js["results"]["Car"]["bev"]["R40"][LEVELS[protocol][1]] > 10.0  # the example is not empty
    assert "| AP_BEV |" in md.read_text()


def test_options_classes_metrics_definition_alpha_thresholds(tmp_path):
    out = tmp_path / "r.json"
    rc = run_cli("--gt", EXAMPLE / "label_2", "--pred", EXAMPLE / "pred_a", "--classes", "Car",
                 "--metrics", "cs_abs,bev", "--cs-definition", "released", "--alpha", "0.5",
                 "--threshold", "cs_abs=0.6", "--threshold", "Car:bev=0.5", "--json", out)
    assert rc == 0
    js = json.loads(out.read_text())
    assert js["cs_definition"] == "released" and js["alpha"] == 0.5
    assert list(js["results"]) == ["Car"] and set(js["results"]["Car"]) == {"cs_abs", "bev"}
    assert js["thresholds"]["Car"] == {"cs_abs": 0.6, "bev": 0.5}
    assert js["cs_match_gate_3d_iou"] == 0.5


def test_frames_default_to_gt_dir_and_missing_results_are_empty(tmp_path):
    gt = tmp_path / "gt"
    pred = tmp_path / "pred"
    shutil.copytree(EXAMPLE / "label_2", gt)
    pred.mkdir()
    shutil.copy(EXAMPLE / "pred_a" / "000000.txt", pred / "000000.txt")
    out = tmp_path / "r.json"
    assert run_cli("--gt", gt, "--pred", pred, "--json", out) == 0
    js = json.loads(out.read_text())
    assert js["num_frames"] == 30
    full = tmp_path / "full.json"
    assert run_cli("--gt", gt, "--pred", EXAMPLE / "pred_a", "--json", full) == 0
    assert (js["results"]["Car"]["bev"]["R40"]["moderate"]
            < json.loads(full.read_text())["results"]["Car"]["bev"]["R40"]["moderate"])


GOOD = "Car 0.00 0 0.00 100 100 200 160 1.5 1.6 4.0 0.0 1.6 20.0 0.0 0.9\n"
BAD_LINES = {
    "columns": ("Car 0.00 0 0.00 100 100 200 160 1.5 1.6 4.0 0.0 1.6 20.0 0.9\n", "no score"),
    "word": ("Car 0.00 0 0.00 100 100 200 160 1.5 abc 4.0 0.0 1.6 20.0 0.0 0.9\n", "not a number"),
    "nan": ("Car 0.00 0 0.00 100 100 200 160 1.5 1.6 4.0 nan 1.6 20.0 0.0 0.9\n", "not finite"),
    "inf": ("Car 0.00 0 0.00 100 100 200 160 1.5 1.6 4.0 0.0 1.6 inf 0.0 0.9\n", "not finite"),
    "negative": ("Car 0.00 0 0.00 100 100 200 160 1.5 -1.6 4.0 0.0 1.6 20.0 0.0 0.9\n", "positive"),
    "short": ("Car 0.00 0 0.00 100 100 200 160\n", "expected 16 columns"),
}


@pytest.mark.parametrize("case", sorted(BAD_LINES))
def test_malformed_result_exits_1_with_file_line(tmp_path, capsys, case):
    gt = tmp_path / "gt"
    pred = tmp_path / "pred"
    gt.mkdir()
    pred.mkdir()
    (gt / "000000.txt").write_text(GOOD[:-5] + "\n")
    (gt / "000001.txt").write_text(GOOD[:-5] + "\n")
    line, words = BAD_LINES[case]
    (pred / "000000.txt").write_text(GOOD)
    (pred / "000001.txt").write_text(GOOD + line)
    out = tmp_path / "r.json"
    rc = run_cli("--gt", gt, "--pred", pred, "--json", out)
    err = capsys.readouterr().err
    assert rc == 1
    assert f"{pred / '000001.txt'}:2:" in err and words in err
    assert "Traceback" not in err
    assert not out.exists()


def test_malformed_label_and_missing_split_frame(tmp_path, capsys):
    gt = tmp_path / "gt"
    pred = tmp_path / "pred"
    gt.mkdir()
    pred.mkdir()
    (gt / "000000.txt").write_text("Car 0.00 0 0.00 100 100 200 160 1.5 1.6 4.0 0.0 1.6 20.0\n")
    assert run_cli("--gt", gt, "--pred", pred) == 1
    assert f"{gt / '000000.txt'}:1:" in capsys.readouterr().err
    (gt / "000000.txt").write_text(GOOD[:-5] + "\n")
    split = tmp_path / "split.txt"
    split.write_text("000000\n000007\n")
    out = tmp_path / "r.json"
    assert run_cli("--gt", gt, "--pred", pred, "--split", split, "--json", out) == 1
    err = capsys.readouterr().err
    assert "000007" in err and f"{split}:2:" in err and not out.exists()
    assert run_cli("--gt", tmp_path / "nope", "--pred", pred) == 1
    assert "label directory not found" in capsys.readouterr().err


def test_bad_arguments_are_usage_errors(tmp_path):
    with pytest.raises(SystemExit) as e:
        run_cli("--gt", EXAMPLE / "label_2", "--pred", EXAMPLE / "pred_a", "--metrics", "bev,foo")
    assert e.value.code == 2
    with pytest.raises(SystemExit):
        run_cli("--gt", EXAMPLE / "label_2")  # no --pred
    with pytest.raises(SystemExit):
        run_cli("compare", EXAMPLE / "pred_a", "--gt", EXAMPLE / "label_2")  # one run only


def test_compare_writes_png_and_json(tmp_path, capsys):
    png = tmp_path / "diff.png"
    out = tmp_path / "diff.json"
    rc = run_cli("compare", EXAMPLE / "pred_a", EXAMPLE / "pred_b", "--gt", EXAMPLE / "label_2",
                 "--out", png, "--json", out, "--bins", "10", "--hist", tmp_path / "hist.png")
    assert rc == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "hist.png").read_bytes()[:4] == b"\x89PNG"
    js = json.loads(out.read_text())
    pd = js["classes"]["Car"]["proportion_difference"]
    assert len(pd["diff"]) == 10 and len(pd["edges"]) == 11
    # pred_b has half the position noise: its gaps sit closer to zero
    assert js["classes"]["Car"]["b"]["median"] < js["classes"]["Car"]["a"]["median"]
    assert sum(pd["diff"][:3]) > 0
    assert "P_B" in capsys.readouterr().out


def test_oracle_prints_and_writes_what_each_part_of_the_boxes_costs(tmp_path, capsys):
    """``eval oracle``: the AP with each part of the matched detections replaced by its label's,
    the ceiling, and with --bootstrap each gain's paired interval around it."""
    out = tmp_path / "oracle.json"
    assert run_cli("oracle", "--gt", EXAMPLE / "label_2", "--pred", EXAMPLE / "pred_a", "--classes", "Car",
                   "--metrics", "bev,3d", "--bootstrap", "20", "--json", out) == 0
    printed = capsys.readouterr().out
    assert "125 labels" in printed and "BEV IoU > 0.3" in printed and "heading" in printed
    js = json.loads(out.read_text())
    assert js["level"] == "moderate" and js["iou_gate"] == 0.3 and js["frames"] == 30
    car = js["classes"]["Car"]
    assert set(car["ap"]) == {"as_detected", "bev_centre", "elevation", "size", "heading", "all"}
    ap = car["ap"]
    assert ap["elevation"]["bev"] == ap["as_detected"]["bev"]  # a bottom's height is not in the BEV box
    assert ap["all"]["3d"] > ap["as_detected"]["3d"] and ap["all"]["bev"] <= car["ceiling"]["bev"]
    assert 0 < car["matched"] <= car["labels"] == 125
    for part, by_metric in car["gain_intervals"]["parts"].items():
        for m, iv in by_metric.items():
            assert iv["low"] <= iv["value"] <= iv["high"]
            assert iv["value"] == pytest.approx(ap[part][m] - ap["as_detected"][m], abs=1e-3)
    # a looser gate matches more detections; the overall protocol reads its own level
    assert run_cli("oracle", "--gt", EXAMPLE / "label_2", "--pred", EXAMPLE / "pred_a", "--classes", "Car",
                   "--protocol", "overall", "--iou-gate", "0.1", "--json", out) == 0
    wide = json.loads(out.read_text())
    assert wide["level"] == "overall" and wide["classes"]["Car"]["matched"] > car["matched"]
    assert "gain_intervals" not in wide["classes"]["Car"]


def test_oracle_usage_errors(tmp_path):
    for args in (["oracle", EXAMPLE / "pred_a", "--gt", EXAMPLE / "label_2"],  # the results go to --pred
                 ["oracle", "--gt", EXAMPLE / "label_2"],
                 ["oracle", "--gt", EXAMPLE / "label_2", "--pred", EXAMPLE / "pred_a", "--markdown", tmp_path / "x"]):
        with pytest.raises(SystemExit) as e:
            run_cli(*args)
        assert e.value.code == 2


def test_eval_does_not_import_torch():
    code = ("import sys; from cornerpoint3d.commands.main import main; "
            f"rc = main(['eval', '--gt', {str(EXAMPLE / 'label_2')!r}, '--pred', {str(EXAMPLE / 'pred_a')!r}]); "
            "assert rc == 0; assert 'torch' not in sys.modules, 'torch imported'; print('ok')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip().endswith("ok")


def test_batched_reader_equals_strict_reader_and_falls_back(tmp_path, capsys):
    import numpy as np

    from cornerpoint3d.metrics.frameset import FrameSet
    from cornerpoint3d.metrics.loading import load_frames, load_frameset

    fast = load_frameset(EXAMPLE / "label_2", EXAMPLE / "pred_a", EXAMPLE / "val.txt")
    ids, gts, dets = load_frames(EXAMPLE / "label_2", EXAMPLE / "pred_a", EXAMPLE / "val.txt")
    strict = FrameSet.from_objects(ids, gts, dets)
    for side in ("gt", "det"):
        a, b = getattr(fast, side), getattr(strict, side)
        for name in a.__dataclass_fields__:
            assert np.array_equal(getattr(a, name), getattr(b, name)), (side, name)
    # a GT file mixing 15 and 16 columns takes the strict path, which names the line
    gt = tmp_path / "gt"
    shutil.copytree(EXAMPLE / "label_2", gt)
    with open(gt / "000003.txt", "a") as f:
        f.write(GOOD)
    assert run_cli("--gt", gt, "--pred", EXAMPLE / "pred_a") == 1
    err = capsys.readouterr().err
    assert f"{gt / '000003.txt'}:" in err and "score" in err
    # KITTI submission layout: RESULT_DIR/data/*.txt
    sub = tmp_path / "sub"
    shutil.copytree(EXAMPLE / "pred_a", sub / "data")
    out_a, out_b = tmp_path / "a.json", tmp_path / "b.json"
    assert run_cli("--gt", EXAMPLE / "label_2", "--pred", sub, "--json", out_a) == 0
    assert run_cli("--gt", EXAMPLE / "label_2", "--pred", EXAMPLE / "pred_a", "--json", out_b) == 0
    assert json.loads(out_a.read_text())["results"] == json.loads(out_b.read_text())["results"]


def test_a_class_name_typo_in_the_labels_gets_one_warning_line(tmp_path, capsys):
    gt = tmp_path / "label_2"
    shutil.copytree(EXAMPLE / "label_2", gt)
    first = sorted(gt.glob("*.txt"))[:2]
    for path in first:
        path.write_text(path.read_text().replace("Car ", "Cra ", 1))
    assert run_cli("--gt", gt, "--pred", EXAMPLE / "pred_a", "--json", tmp_path / "r.json") == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "class name" in line]
    assert len(err) == 1 and str(gt) in err[0] and "'Cra' x2" in err[0]
    assert main(["eval", "compare", str(EXAMPLE / "pred_a"), str(EXAMPLE / "pred_b"), "--gt", str(gt)]) == 0
    assert sum("class name" in line for line in capsys.readouterr().err.splitlines()) == 1


def test_another_datasets_class_names_in_the_labels_get_no_warning(tmp_path, capsys):
    from cornerpoint3d.metrics.label_names import unknown_names

    assert unknown_names(["bus", "Car", "traffic_cone", "Sign", "Cra", "Cra", "buss"]) == {"Cra": 2, "buss": 1}
    gt = tmp_path / "label_2"
    shutil.copytree(EXAMPLE / "label_2", gt)
    path = sorted(gt.glob("*.txt"))[0]
    path.write_text(path.read_text().replace("Car ", "bus ", 1))
    assert run_cli("--gt", gt, "--pred", EXAMPLE / "pred_a", "--json", tmp_path / "r.json") == 0
    assert not [line for line in capsys.readouterr().err.splitlines() if "class name" in line]


def test_an_empty_result_folder_gets_one_warning_line(tmp_path, capsys):
    (tmp_path / "pred").mkdir()
    assert run_cli("--gt", EXAMPLE / "label_2", "--pred", tmp_path / "pred", "--classes", "Car") == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and str(tmp_path / "pred") in err[0] and "no detections" in err[0]


def test_classes_default_to_those_the_predictions_hold(tmp_path, capsys):
    pred = tmp_path / "pred"
    pred.mkdir()
    for path in (EXAMPLE / "pred_a").glob("*.txt"):  # a Car-only model
        (pred / path.name).write_text("".join(ln + "\n" for ln in path.read_text().splitlines() if ln.startswith("Car ")))
    out = tmp_path / "r.json"
    assert run_cli("--gt", EXAMPLE / "label_2", "--pred", pred, "--json", out) == 0
    assert set(json.loads(out.read_text())["results"]) == {"Car"}
    assert run_cli("--gt", EXAMPLE / "label_2", "--pred", pred, "--json", out, "--classes", "Car,Cyclist") == 0
    assert set(json.loads(out.read_text())["results"]) == {"Car", "Cyclist"}  # --classes wins
    from cornerpoint3d.metrics.label_names import default_classes

    assert default_classes(["Van", "Tram", "DontCare"]) == ("Tram", "Van") and default_classes([]) == (
        "Car", "Pedestrian", "Cyclist")


def test_labels_without_a_ground_truth_object_of_any_evaluated_class_are_an_error(tmp_path, capsys):
    gt = tmp_path / "label_2"
    shutil.copytree(EXAMPLE / "label_2", gt)
    for path in gt.glob("*.txt"):  # Waymo's naming: every car a "Vehicle"
        path.write_text(path.read_text().replace("Car ", "Vehicle "))
    out = tmp_path / "r.json"
    assert run_cli("--gt", gt, "--pred", EXAMPLE / "pred_a", "--classes", "Car", "--json", out) == 1
    err = capsys.readouterr().err
    assert "no ground-truth object of Car" in err and str(gt) in err and "Traceback" not in err
    assert not out.exists()
    assert main(["eval", "compare", str(EXAMPLE / "pred_a"), str(EXAMPLE / "pred_b"), "--gt", str(gt)]) == 1
    assert "no ground-truth object of Car" in capsys.readouterr().err
    # one class with ground truth is enough: the others are evaluated (and are 0) as before
    assert run_cli("--gt", gt, "--pred", EXAMPLE / "pred_a", "--classes", "Car,Pedestrian", "--json", out) == 0
