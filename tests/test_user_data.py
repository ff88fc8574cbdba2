"""A user's own data (issue 13): predict and test agree, outputs are complete or absent, errors are one line.

The real KITTI frames and the nuScenes sweep of tests/data/real and the shipped
checkpoints serve the model items; small sim sets and hand-made folders the rest.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from cornerpoint3d.commands.main import main
from cornerpoint3d.data.formats.kitti import read_kitti_file
from cornerpoint3d.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
KITTI = ROOT / "tests" / "data" / "real" / "kitti_object_vis" / "data" / "object" / "training"
NUSCENES = ROOT / "tests" / "data" / "real" / "mmdetection3d" / "demo" / "data" / "nuscenes"
CENTERPOINT = ROOT / "checkpoints" / "centerpoint_sim-waymo.pt"


@pytest.fixture()
def real_kitti(tmp_path) -> Path:
    """The three real KITTI frames in a KITTI layout of their own (velodyne, calib, label_2)."""
    root = tmp_path / "kitti"
    for sub in ("velodyne", "calib", "label_2"):
        shutil.copytree(KITTI / sub, root / "training" / sub)
    return root


def _detections(stdout: str) -> np.ndarray:
    """``(K, 8)`` score, x, y, z, l, w, h, yaw of the boxes ``predict`` printed."""
    rows = [line.split()[1:] for line in stdout.splitlines() if re.match(r"^[A-Z]\w*\s+\d\.\d{3}\s", line)]
    return np.array(rows, dtype=np.float64).reshape(-1, 8)


# ---------------------------------------------------------------- 1. predict and test agree
def test_predict_writes_the_rows_test_writes_for_the_same_frame(real_kitti, tmp_path, capsys):
    out, test_out = tmp_path / "000001.txt", tmp_path / "test"
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "kitti", "--calib",
                 str(KITTI / "calib" / "000001.txt"), "--kitti-out", str(out), str(KITTI / "velodyne" / "000001.bin")]) == 0
    assert main(["test", "--ckpt", str(CENTERPOINT), "--data", str(real_kitti), "--split", "all", "--domain", "kitti",
                 "--out", str(test_out), "--no-eval"]) == 0
    mine, theirs = read_kitti_file(out, require_score=True), read_kitti_file(test_out / "predictions" / "000001.txt",
                                                                              require_score=True)
    assert 0 < len(mine) == len(theirs)
    np.testing.assert_allclose(mine.camera_boxes(), theirs.camera_boxes(), atol=1e-3)
    np.testing.assert_allclose(mine.score, theirs.score, atol=1e-4)
    assert np.all(mine.location[:, 2] > 0) and np.all(mine.bbox[:, 2] > mine.bbox[:, 0])  # in front, real 2D boxes
    summary = json.loads((test_out / "summary.json").read_text())
    assert summary["ego_radius"] == 2.5 and summary["fov_filtered"] is True


def test_kitti_rows_without_a_calib_are_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "000001.txt"
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "kitti", "--kitti-out", str(out),
                 str(KITTI / "velodyne" / "000001.bin")]) == 1
    err = capsys.readouterr().err
    assert "needs --calib" in err and "0x0 2D boxes" in err and not out.exists()


# ---------------------------------------------------------------- 2. ego points
def test_no_car_is_detected_on_the_sensor_vehicle(capsys):
    sweep = next(NUSCENES.glob("*.pcd.bin"))
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "nuscenes", "--features", "5",
                 "--intensity-scale", "255", "--score-threshold", "0.1", str(sweep)]) == 0
    dets = _detections(capsys.readouterr().out)
    assert len(dets) > 10
    assert np.hypot(dets[:, 1], dets[:, 2]).min() > 3.0


def test_predict_prints_yaw_in_minus_pi_to_pi(capsys):
    from cornerpoint3d.geometry.boxes import normalize_yaw

    np.testing.assert_allclose(normalize_yaw(np.array([np.pi, -np.pi, 6.575, -4.0, 0.5])),
                               [np.pi, np.pi, 6.575 - 2 * np.pi, 2 * np.pi - 4.0, 0.5])
    sweep = next(NUSCENES.glob("*.pcd.bin"))  # SECOND's anchor decoding gives yaws up to about 6.9 here
    assert main(["predict", "--ckpt", str(ROOT / "checkpoints" / "second_sim-waymo.pt"), "--domain", "nuscenes",
                 "--score-threshold", "0", str(sweep)]) == 0
    yaw = _detections(capsys.readouterr().out)[:, 7]
    assert len(yaw) > 10 and np.all((yaw > -np.pi) & (yaw <= np.pi + 5e-4)), yaw[np.abs(yaw) > np.pi]


def test_ego_filter_leaves_simulated_domains_alone():
    from cornerpoint3d.data.domain import DomainInfo
    from cornerpoint3d.data.integration import DataIntegration
    from cornerpoint3d.sim.config import load_domain
    from cornerpoint3d.sim.generate import domain_json

    for name in ("kitti", "nuscenes", "waymo"):
        domain = DomainInfo.from_dict(domain_json(load_domain(name), 0, 2, 0.5))
        integration = DataIntegration.for_domain(domain)
        assert integration.ego_radius == 0.0
        assert not any(type(t).__name__ == "EgoFilter" for t in integration.pre_augmentation())
    assert DataIntegration.for_dataset("nuscenes").ego_radius == 2.0
    assert DataIntegration.for_dataset("kitti", ego_radius=1.0).ego_radius == 1.0


# ---------------------------------------------------------------- 3. what predict shows
def test_predict_prints_and_draws_confident_boxes_only(tmp_path, capsys):
    png = tmp_path / "p.png"
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "kitti", "--png", str(png),
                 str(KITTI / "velodyne" / "000001.bin")]) == 0
    out = capsys.readouterr().out
    dets = _detections(out)
    assert "score >= 0.3" in out and np.all(dets[:, 0] >= 0.3) and png.stat().st_size > 10_000
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "kitti", str(empty)]) == 1
    assert "holds no points" in capsys.readouterr().err


def test_picture_view_fits_the_points_and_the_model_range():
    from cornerpoint3d.viz.bev import bev_view

    points = np.array([[0.0, -20.0, 0.0], [80.0, 30.0, 0.0]])
    x0, y0, x1, y1 = bev_view(points, (-38.4, -38.4, -2, 38.4, 38.4, 4))
    assert -5 < x0 < 0 and 38.4 < x1 < 43 and -25 < y0 < -20 and 30 < y1 < 35
    assert bev_view(points) == pytest.approx((-4.0, -24.0, 84.0, 34.0))


# ---------------------------------------------------------------- 4. a bad frame in a dataset
@pytest.mark.parametrize("damage", ["truncated_bin", "label_17_columns"])
def test_a_bad_frame_stops_test_in_one_line_and_leaves_no_folder(real_kitti, tmp_path, capsys, damage):
    if damage == "truncated_bin":
        bad = real_kitti / "training" / "velodyne" / "000001.bin"
        bad.write_bytes(bad.read_bytes()[:1001])
    else:
        bad = real_kitti / "training" / "label_2" / "000001.txt"
        bad.write_text(bad.read_text().splitlines()[0] + " 0.5 0.5\n")
    out = tmp_path / "X" / "tests" / "out"  # the parents too are made by `test`, and removed again
    assert main(["test", "--ckpt", str(CENTERPOINT), "--data", str(real_kitti), "--split", "all",
                 "--domain", "kitti", "--out", str(out)]) == 1  # the shipped config loads in a worker process
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and "Traceback" not in err, err
    assert not (tmp_path / "X").exists()


def test_a_bad_frame_stops_train_and_leaves_no_run_folder(tmp_path, capfd):
    data = tmp_path / "sim"
    assert main(["sim", "generate", "--domain", "waymo", "--frames", "2", "--seed", "1", "--val-fraction", "0",
                 "--out", str(data), "--no-progress"]) == 0
    bad = data / "training" / "velodyne" / "000001.bin"
    bad.write_bytes(bad.read_bytes()[:1001])
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(f"""
data: {{root: {data}, class_names: [Car], point_features: 3, max_voxels_train: 4000, max_voxels_test: 4000}}
grid: {{point_range: [-25.6, -25.6, -2.0, 25.6, 25.6, 4.0], voxel_size: [0.8, 0.8, 0.3]}}
model:
  vfe: {{num_point_features: 3}}
  backbone_3d: {{channels: [4, 8, 8, 8], blocks_per_stage: [0, 0, 0, 0], out_channels: 8, stage4_padding_z: 1}}
  bev_backbone: {{layer_nums: [0], layer_strides: [1], num_filters: [8], upsample_strides: [2],
                  num_upsample_filters: [8]}}
  head: {{type: centre_heatmap, head_channels: 8, num_conv: 1}}
train: {{iterations: 2, batch_size_per_gpu: 2, checkpoint_every: 1, num_workers: 1, tensorboard: true}}
""")
    run = tmp_path / "run"
    assert main(["train", str(cfg), "--out", str(run), "--device", "cpu", "--threads", "1"]) == 1
    err = capfd.readouterr().err.strip()  # (training may run in processes of its own)
    assert str(bad) in err.splitlines()[-1] and "Traceback" not in err, err
    assert not run.exists()


# ---------------------------------------------------------------- 5. re-running test into --out
def test_rerunning_test_replaces_the_output_folder_as_a_whole(real_kitti, tmp_path, capsys):
    out = tmp_path / "out"
    base = ["test", "--ckpt", str(CENTERPOINT), "--data", str(real_kitti), "--split", "all", "--domain", "kitti",
            "--no-eval", "--out", str(out)]
    assert main(base + ["--limit", "2"]) == 0
    (out / "notes.txt").write_text("mine")
    assert main(base + ["--limit", "1"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["predictions", "summary.json"]
    assert [p.name for p in (out / "predictions").iterdir()] == ["000000.txt"]
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("x")
    assert main(base[:-1] + [str(foreign)]) == 1
    assert "did not write" in capsys.readouterr().err and (foreign / "thesis.tex").exists()


# ---------------------------------------------------------------- 6. eval and odd folder entries
def _eval_set(tmp_path: Path):
    gt, pred = tmp_path / "gt", tmp_path / "pred"
    gt.mkdir()
    pred.mkdir()
    label = "Car 0.00 0 0.0 100.0 150.0 300.0 250.0 1.5 1.6 3.9 2.0 1.6 15.0 0.0"
    for fid in ("000000", "000001"):
        (gt / f"{fid}.txt").write_text(label + "\n")
        (pred / f"{fid}.txt").write_text(label + " 0.9\n")
    return gt, pred


def test_eval_refuses_a_folder_named_like_a_frame_and_lists_stray_files(tmp_path, capsys):
    gt, pred = _eval_set(tmp_path)
    (gt / "notes.txt").write_text("Car 0.00 0 0.0 100.0 150.0 300.0 250.0 1.5 1.6 3.9 2.0 1.6 25.0 0.0\n")
    shutil.copy(gt / "000001.txt", gt / "000001 (copy).txt")
    out = tmp_path / "r.json"
    assert main(["eval", "--gt", str(gt), "--pred", str(pred), "--classes", "Car", "--json", str(out)]) == 0
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "notes.txt" in err and "000001 (copy).txt" in err
    assert json.loads(out.read_text())["num_gt"]["Car"]["easy"] == 2  # the strays are not frames
    (pred / "000000.txt").unlink()
    (pred / "000000.txt").mkdir()
    assert main(["eval", "--gt", str(gt), "--pred", str(pred)]) == 1
    assert "not a regular file" in capsys.readouterr().err
    (gt / "000001.txt").unlink()
    (gt / "000001.txt").mkdir()
    assert main(["eval", "--gt", str(gt), "--pred", str(pred)]) == 1
    assert str(gt / "000001.txt") in capsys.readouterr().err


# ---------------------------------------------------------------- 7. output paths
def test_output_paths_that_name_folders_are_refused_before_any_work(tmp_path, capsys):
    gt, pred = _eval_set(tmp_path)
    assert main(["eval", "--gt", str(tmp_path / "absent"), "--pred", str(pred), "--json", str(tmp_path)]) == 1
    assert "--json names an existing folder" in capsys.readouterr().err
    points = KITTI / "velodyne" / "000001.bin"
    for flag, value in (("--kitti-out", str(tmp_path / "results") + "/"), ("--png", str(tmp_path))):
        assert main(["predict", "--ckpt", str(tmp_path / "absent.pt"), "--domain", "kitti", flag, value,
                     str(points)]) == 1
        assert flag in capsys.readouterr().err  # refused before the (missing) checkpoint is read


# ---------------------------------------------------------------- 8. file modes
def test_atomic_outputs_honour_the_umask(tmp_path):
    from cornerpoint3d.io_utils import atomic_write_text, replaced_directory

    old = os.umask(0o027)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
        with replaced_directory(tmp_path / "run") as d:
            (d / "f").write_text("y")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o750


# ---------------------------------------------------------------- 9. checkpoint errors
class _RunsCode:
    def __reduce__(self):
        return (os.system, ("true",))


def test_checkpoint_errors_say_what_is_wrong_in_one_line(tmp_path):
    from cornerpoint3d.engine.checkpoint import load_checkpoint
    from cornerpoint3d.engine.inference import load_trained_model

    cases = {"random.pt": b"\x13\x37" * 500, "text.pt": b"hello\n"}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    torch.save({"a": _RunsCode()}, tmp_path / "code.pt")
    for name, expected in (("random.pt", "not a checkpoint"), ("text.pt", "not a checkpoint"),
                           ("code.pt", "would run code (posix.system)")):
        with pytest.raises(InputError) as info:
            load_checkpoint(tmp_path / name)
        text = str(info.value)
        assert expected in text and "weights_only" not in text and "\n" not in text and "\x1b" not in text
    ckpt = torch.load(CENTERPOINT, weights_only=True)
    key = next(iter(ckpt["model"]))
    ckpt["model"][key] = torch.zeros(3, 1)
    del ckpt["model"][list(ckpt["model"])[-1]]
    torch.save(ckpt, tmp_path / "shapes.pt")
    with pytest.raises(InputError, match=rf"1 missing .*1 of another shape \(first '{re.escape(key)}'"):
        load_trained_model(tmp_path / "shapes.pt", torch.device("cpu"))


def test_split_all_is_offered_and_a_missing_imagesets_file_says_so(real_kitti, tmp_path, capsys):
    for command in ("test", "eval"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        helptext = " ".join(capsys.readouterr().out.split())
        split_help = helptext[helptext.rindex("--split"):].split(" --")[0]  # the option's own help
        assert re.search(r"\ball\b", split_help), (command, split_help)
    assert main(["test", "--ckpt", str(CENTERPOINT), "--data", str(real_kitti), "--split", "val", "--domain", "kitti",
                 "--out", str(tmp_path / "out")]) == 1
    assert f"no ImageSets/val.txt in {real_kitti}; use --split all for every frame" in capsys.readouterr().err
    labels, pred = real_kitti / "training" / "label_2", tmp_path / "pred"
    pred.mkdir()
    for path in labels.glob("*.txt"):  # the labels as results, score 1
        (pred / path.name).write_text("".join(f"{ln} 1.0\n" for ln in path.read_text().splitlines() if ln.strip()))
    assert main(["eval", "--gt", str(labels), "--pred", str(pred), "--split", "all", "--classes", "Car"]) == 0
    assert "Car" in capsys.readouterr().out


# ---------------------------------------------------------------- 10. small CLI defects
def test_small_cli_defects(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["predict", "--ckpt", "x.pt", "--features", "0", "--domain", "kitti", "p.bin"])
    assert stop.value.code == 2 and "integer >= 3" in capsys.readouterr().err
    notice = logging.LogRecord("torch.fx._symbolic_trace", logging.WARNING, "", 0,
                               "is_fx_tracing will return true for both", None, None)
    import cornerpoint3d.engine  # noqa: F401  (installs the filter)

    assert not logging.getLogger("torch.fx._symbolic_trace").filter(notice)
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert main(["train", str(empty), "--out", str(tmp_path / "run")]) == 1
    assert "the config file is empty" in capsys.readouterr().err and not (tmp_path / "run").exists()
    sim = tmp_path / "sim"
    for frames in ("3", "4"):
        assert main(["sim", "generate", "--domain", "nuscenes", "--frames", frames, "--out", str(sim),
                     "--no-progress"]) == 0
    assert len(list((sim / "training" / "label_2").glob("*.txt"))) == 4


def test_predict_drops_nan_rows_of_a_pcd_on_request(tmp_path, capsys):
    rows = np.fromfile(KITTI / "velodyne" / "000001.bin", dtype="<f4").reshape(-1, 4)[::20, :3].copy()
    rows[::7] = np.nan
    pcd = tmp_path / "organised.pcd"
    pcd.write_text(f"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {len(rows)}\nHEIGHT 1\n"
                   f"POINTS {len(rows)}\nDATA ascii\n" + "\n".join(" ".join(f"{v:.3f}" for v in r) for r in rows))
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "kitti", str(pcd)]) == 1
    assert "NaN" in capsys.readouterr().err
    assert main(["predict", "--ckpt", str(CENTERPOINT), "--domain", "kitti", "--drop-non-finite", str(pcd)]) == 0


# ---------------------------------------------------------------- 11. pictures
def test_compare_names_and_histogram_bins(tmp_path, monkeypatch):
    from cornerpoint3d.metrics.compare import run_names
    from cornerpoint3d.viz import gcs_plots

    assert run_names("runs/cp/predictions", "runs/corner/predictions", None, None) == \
        ("cp/predictions", "corner/predictions")
    assert run_names("a", "b", "CenterPoint", None) == ("CenterPoint", "b")
    drawn = {}
    monkeypatch.setattr(gcs_plots, "_save", lambda fig, path: drawn.update(ax=fig.axes[0]))
    gaps = np.array([0.05, 0.5, 1.95, 1.96])
    gcs_plots.plot_gap_histograms([gaps], ["A = x"], tmp_path / "h.png", bins=4, interval=(0.0, 2.0))
    (step,) = [p for p in drawn["ax"].patches]
    values, edges, _ = step.get_data()
    assert len(values) == 4 and values[-1] == pytest.approx(50.0) and edges[-1] == 2.0


def test_picture_title_counts_what_is_in_view_by_class():
    from cornerpoint3d.viz.bev import view_counts

    boxes = np.array([[5, 0, 0, 4, 2, 1.5, 0], [8, 2, 0, 1, 1, 1.8, 0], [90, 0, 0, 4, 2, 1.5, 0.0]])
    names = ["Car", "Pedestrian", "Car"]
    assert view_counts((-10, -10, 40, 10), boxes, names, boxes[:1]) == "1 Car GT, 1 other GT, 1 predictions in view"


# ---------------------------------------------------------------- 12. help and the command reference agree
def _all_parsers():
    import argparse

    from cornerpoint3d.commands.main import COMMANDS, build_parser

    for name in COMMANDS:
        parser = build_parser([name])
        stack = [(name, parser._subparsers._group_actions[0].choices[name])]
        while stack:
            path, p = stack.pop()
            yield path, p
            for action in p._actions:
                if isinstance(action, argparse._SubParsersAction):
                    stack += [(f"{path} {sub}", sp) for sub, sp in action.choices.items()]


def _command_sections(text: str) -> dict:
    """``{"study run": section text, ...}``: each heading ``#... `cornerpoint3d PATH``` of the command
    reference with the text up to the next heading of the same or a higher level (fenced code blocks,
    whose ``#`` lines are comments, are not searched for headings)."""
    prose = re.sub(r"^```.*?^```", lambda m: re.sub(r"[^\n]", " ", m.group(0)), text, flags=re.MULTILINE | re.DOTALL)
    headings = [(m.start(), len(m.group(1)), m.group(2)) for m in
                re.finditer(r"^(#+) `cornerpoint3d ?([a-z ]*)`\s*$", prose, flags=re.MULTILINE)]
    all_headings = [(m.start(), len(m.group(1))) for m in re.finditer(r"^(#+) ", prose, flags=re.MULTILINE)]
    sections = {}
    for start, level, path in headings:
        end = next((s for s, lv in all_headings if s > start and lv <= level), len(text))
        sections[path.strip()] = text[start:end]
    return sections


def test_every_flag_has_help_and_is_in_the_command_reference():
    import argparse

    sections = _command_sections((ROOT / "docs" / "commands.md").read_text(encoding="utf-8"))
    missing_help, missing_doc = [], []
    for path, parser in _all_parsers():
        section = sections.get(path)
        if section is None:
            missing_doc.append(f"{path} (no section)")
            continue
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)) or not action.option_strings:
                continue
            flag = max(action.option_strings, key=len)
            if not action.help:
                missing_help.append(f"{path} {flag}")
            if not re.search(re.escape(flag) + r"(?![\w-])", section):
                missing_doc.append(f"{path} {flag}")
    assert not missing_help, f"flags without help text: {missing_help}"
    assert not missing_doc, f"commands or flags missing from their section of docs/commands.md: {missing_doc}"


# ---------------------------------------------------------------- training on a real KITTI folder
def test_train_on_real_kitti_names_its_kind_and_records_it(real_kitti, tmp_path):
    run = tmp_path / "run"
    assert main(["train", str(ROOT / "configs/cpu/centerpoint_sim-waymo.yaml"), "--data", str(real_kitti),
                 "--domain", "kitti", "--set", "data.split=all", "--iterations", "1", "--processes", "1",
                 "--threads", "1", "--out", str(run)]) == 0
    (ckpt,) = sorted((run / "checkpoints").glob("iter_*.pt"))
    stored = torch.load(ckpt, map_location="cpu", weights_only=True)
    assert stored["training_data"]["domain"] == "kitti"
    assert stored["training_data"]["simulator_version"] is None


def test_train_without_the_kind_of_a_real_folder_says_so_once(real_kitti, tmp_path, capfd):
    run = tmp_path / "run"
    code = main(["train", str(ROOT / "configs/cpu/centerpoint_sim-waymo.yaml"), "--data", str(real_kitti),
                 "--set", "data.split=all", "--iterations", "1", "--processes", "2", "--out", str(run)])
    err = capfd.readouterr().err
    assert code != 0 and not run.exists()
    assert err.count("no domain.json") == 1 and "--domain kitti" in err
