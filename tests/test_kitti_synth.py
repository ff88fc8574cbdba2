"""The synthetic KITTI evaluation-set generator (cornerpoint3d.metrics.synthetic and its command line
benchmarks/kitti_synth.py) writes valid, consistent files."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from kitti_synth import SynthConfig, generate_kitti_set, main  # noqa: E402

from cornerpoint3d.data.formats.kitti import read_kitti_file  # noqa: E402
from cornerpoint3d.geometry.boxes import wrap_angle  # noqa: E402
from cornerpoint3d.geometry.calib import KITTI_IMAGE_SIZE, KittiCalib  # noqa: E402
from cornerpoint3d.metrics.synthetic import (  # noqa: E402
    kitti_calib, random_set, synth_detections, synth_ground_truth)

REAL_CALIB = Path(__file__).resolve().parent / "data/real/kitti_object_vis/data/object/training/calib/000001.txt"

GT_CLASSES = {"Car", "Van", "Truck", "Pedestrian", "Person_sitting", "Cyclist", "DontCare"}


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth")
    cfg = SynthConfig(frames=40, seed=3, empty_result_frame=0.15, missing_result_frame=0.15)
    return out, generate_kitti_set(out, cfg)


def test_layout_and_split(synth):
    out, summary = synth
    ids = (out / "split.txt").read_text().split()
    assert ids == summary.frame_ids and len(ids) == 40 and len(set(ids)) == 40
    assert ids == sorted(ids) and all(len(i) == 6 and i.isdigit() for i in ids)
    assert sorted(p.stem for p in (out / "label_2").glob("*.txt")) == ids
    assert sorted(p.stem for p in (out / "calib").glob("*.txt")) == ids
    written = sorted(p.stem for p in (out / "results" / "data").glob("*.txt"))
    assert written == sorted(set(ids) - set(summary.missing_result_frames))
    assert summary.missing_result_frames and summary.empty_result_frames


def test_ground_truth_is_consistent(synth):
    out, summary = synth
    width, height = KITTI_IMAGE_SIZE
    n_obj = n_dc = 0
    for fid in summary.frame_ids:
        calib = KittiCalib.from_file(out / "calib" / f"{fid}.txt")
        gt = read_kitti_file(out / "label_2" / f"{fid}.txt")
        assert gt.score is None
        assert set(gt.name) <= GT_CLASSES
        dc = gt.name == "DontCare"
        n_dc += int(dc.sum())
        assert np.all(gt.location[dc] == -1000) and np.all(gt.dimensions[dc] == -1) and np.all(gt.alpha[dc] == -10)
        obj = gt.select(~dc)
        n_obj += len(obj)
        if not len(obj):
            continue
        assert np.all((obj.truncated >= 0) & (obj.truncated <= 1))
        assert set(obj.occluded.tolist()) <= {0, 1, 2, 3}
        assert np.all(obj.bbox[:, [0, 1]] >= 0) and np.all(obj.bbox[:, 2] <= width - 1)
        assert np.all(obj.bbox[:, 3] <= height - 1)
        assert np.all(obj.location[:, 2] > 1.0)  # in front of the camera
        # alpha is the observation angle of the written box
        alpha = wrap_angle(obj.rotation_y - np.arctan2(obj.location[:, 0], obj.location[:, 2]))
        assert np.allclose(np.cos(alpha - obj.alpha), 1.0, atol=1e-6)
        # the 2D box is the P2 projection of the 3D box (except heights snapped to 25/40 px)
        lidar = calib.camera_boxes_to_lidar(obj.camera_boxes())
        clipped, raw = calib.lidar_boxes_to_image_boxes(lidar)
        h2d = obj.bbox[:, 3] - obj.bbox[:, 1]
        snapped = np.isin(h2d, (25.0, 40.0))
        assert np.allclose(obj.bbox[~snapped], clipped[~snapped], atol=0.1)
        # truncation is the part of the projection outside the image
        trunc = 1 - np.prod(clipped[:, 2:] - clipped[:, :2], 1) / np.prod(raw[:, 2:] - raw[:, :2], 1)
        assert np.allclose(obj.truncated, trunc, atol=0.02)
    assert n_obj > 40 * 5 and n_dc > 0
    assert summary.n_gt == n_obj and summary.n_dontcare == n_dc


def test_detections_are_valid_results(synth):
    out, summary = synth
    n_det, names = 0, set()
    for fid in summary.frame_ids:
        path = out / "results" / "data" / f"{fid}.txt"
        if fid in summary.missing_result_frames:
            assert not path.exists()
            continue
        det = read_kitti_file(path, require_score=True)
        if fid in summary.empty_result_frames:
            assert len(det) == 0
        n_det += len(det)
        names |= set(det.name)
        assert np.all((det.score > 0) & (det.score < 1))
        assert np.all(np.diff(det.score) <= 0)  # listed by descending score
    assert n_det == summary.n_det > 40 * 6
    assert {"Car", "Pedestrian", "Cyclist"} <= names and "DontCare" not in names
    assert summary.n_small_det > 0  # some detections have 2D boxes under 25 px


def test_deterministic_and_seeded(tmp_path):
    a = generate_kitti_set(tmp_path / "a", SynthConfig(frames=5, seed=11))
    b = generate_kitti_set(tmp_path / "b", SynthConfig(frames=5, seed=11))
    c = generate_kitti_set(tmp_path / "c", SynthConfig(frames=5, seed=12))
    files = lambda root: {p.relative_to(root): p.read_text() for p in sorted(root.rglob("*.txt"))}
    assert files(tmp_path / "a") == files(tmp_path / "b")
    assert files(tmp_path / "a") != files(tmp_path / "c")
    assert a.frame_ids == b.frame_ids


def test_cli_contiguous(tmp_path, capsys):
    assert main(["--frames", "4", "--seed", "1", "--contiguous", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "split.txt").read_text().split() == ["000000", "000001", "000002", "000003"]
    assert "4 frames" in capsys.readouterr().out


def test_cli_bad_calib_is_one_line_error(tmp_path, capsys):
    assert main(["--frames", "2", "--out", str(tmp_path), "--calib", str(tmp_path / "nope.txt")]) == 1
    err = capsys.readouterr().err
    assert "nope.txt" in err and "Traceback" not in err


def test_embedded_calib_is_the_real_kitti_calib(synth):
    out, summary = synth
    real = KittiCalib.from_file(REAL_CALIB)
    for calib in (kitti_calib(), KittiCalib.from_file(out / "calib" / f"{summary.frame_ids[0]}.txt")):
        for name in ("P2", "R0", "Tr_velo_to_cam"):
            np.testing.assert_array_equal(getattr(calib, name), getattr(real, name))


def test_in_memory_set_has_every_rule():
    gts, dets = random_set(40, seed=2)
    assert len(gts) == len(dets) == 40
    names = set().union(*(set(g.name) for g in gts))
    assert {"Car", "Van", "Pedestrian", "Cyclist", "DontCare"} <= names
    assert all(d.score is not None and np.all(np.diff(d.score) <= 0) for d in dets)
    assert all(g.score is None for g in gts)
    again, _ = random_set(40, seed=2)
    assert all(np.array_equal(a.bbox, b.bbox) and np.array_equal(a.name, b.name) for a, b in zip(gts, again))


def test_detector_noise_changes_only_the_box_errors():
    """Same seed, different det_noise: same labels and the same detection decisions, larger errors."""
    frames = [synth_ground_truth(np.random.default_rng(7)) for _ in range(2)]
    assert np.array_equal(frames[0].gt.bbox, frames[1].gt.bbox)
    frame = frames[0]
    err = {}
    for noise in (0.5, 2.0):
        det = synth_detections(frame, np.random.default_rng(8), SynthConfig(det_noise=noise)).det
        err[noise] = det
    assert list(err[0.5].name) != [] and len(err[0.5]) == len(err[2.0])
    gt_xz = frame.gt.location[frame.gt.name != "DontCare"][:, [0, 2]]

    def nearest_gt_error(det):
        d = np.linalg.norm(det.location[:, None, [0, 2]] - gt_xz[None], axis=-1).min(1)
        return np.median(d)

    assert nearest_gt_error(err[0.5]) < nearest_gt_error(err[2.0])
