"""`sim generate`: KITTI layout, determinism, resume, domain.json, labels through the calib, CLI."""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.data.formats.kitti import read_kitti_file
from cornerpoint3d.errors import InputError
from cornerpoint3d.geometry.calib import KittiCalib
from cornerpoint3d.geometry.frames import lidar_to_pseudo_camera
from cornerpoint3d.sim.calib import PSEUDO_TR_VELO_TO_CAM, domain_calib
from cornerpoint3d.sim.config import load_domain
from cornerpoint3d.sim.frame import frame_rng, simulate_frame
from cornerpoint3d.sim.generate import RECORD_NAME, SIMULATOR_VERSION, generate, splits_complete
from cornerpoint3d.sim.labels import frame_labels, occlusion_levels

REQUIRED_KEYS = {"name", "format_version", "point_features", "sensor", "points_frame", "ground_z", "z_shift",
                 "labels_fov_only", "eval_protocol", "classes", "size_stats", "splits", "seed"}


def _digest(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and p.name != "sim_generate.json"}


def test_layout_and_domain_json(tmp_path):
    out = tmp_path / "nus"
    generate("nuscenes", out, frames=5, seed=3, val_fraction=0.4, progress=False)
    for sub, ext in (("velodyne", "bin"), ("label_2", "txt"), ("calib", "txt")):
        assert sorted(p.name for p in (out / "training" / sub).iterdir()) == [f"{i:06d}.{ext}" for i in range(5)]
    assert (out / "ImageSets" / "train.txt").read_text().split() == ["000000", "000001", "000002"]
    assert (out / "ImageSets" / "val.txt").read_text().split() == ["000003", "000004"]
    dj = json.loads((out / "domain.json").read_text())
    assert REQUIRED_KEYS <= set(dj)
    assert dj["name"] == "nuscenes" and dj["format_version"] == 1 and dj["point_features"] == 4
    assert dj["points_frame"] == "sensor" and dj["ground_z"] == pytest.approx(-1.84)
    assert dj["z_shift"] == 1.8 and dj["labels_fov_only"] is False and dj["eval_protocol"] == "overall"
    assert dj["sensor"]["beams"] == 32 and len(dj["sensor"]["elevation_deg"]) == 32
    assert dj["splits"] == {"train": 3, "val": 2} and dj["seed"] == 3
    assert dj["size_stats"]["car"] == load_domain("nuscenes").size_stats()["car"]
    assert dj["simulator_version"] == SIMULATOR_VERSION
    pts = np.fromfile(out / "training" / "velodyne" / "000000.bin", dtype="<f4").reshape(-1, 4)
    assert len(pts) > 10000 and (pts[:, 3] >= 0).all() and (pts[:, 3] <= 1).all()
    wj = generate("waymo", tmp_path / "w", frames=1, seed=0, progress=False)
    dw = json.loads((tmp_path / "w" / "domain.json").read_text())
    assert dw["points_frame"] == "vehicle_ground" and dw["ground_z"] == pytest.approx(0.0) and dw["z_shift"] == 0.0
    assert wj.generated == 1


def test_same_seed_same_bytes_any_worker_count_and_resume(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    generate("nuscenes", a, frames=6, seed=11, progress=False)
    generate("nuscenes", b, frames=6, seed=11, workers=2, progress=False)
    assert _digest(a) == _digest(b)
    # Interrupted run: a frame without its label is redone, complete frames are skipped.
    (a / "training" / "label_2" / "000004.txt").unlink()
    (a / "training" / "velodyne" / "000002.bin").unlink()
    (a / "training" / "velodyne" / ".000002.bin.x1y2.tmp").write_bytes(b"torn")  # left by a killed run
    summary = generate("nuscenes", a, frames=6, seed=11, progress=False)
    assert summary.generated == 2 and summary.skipped == 4
    assert not list((a / "training" / "velodyne").glob(".*.tmp"))
    assert _digest(a) == _digest(b)
    c = tmp_path / "c"
    generate("nuscenes", c, frames=2, seed=12, progress=False)
    assert _digest(c)["training/velodyne/000000.bin"] != _digest(a)["training/velodyne/000000.bin"]


def test_a_domain_generated_for_testing_only_gets_its_other_frames_later(tmp_path):
    """``splits=("val",)`` writes the val frames, the lists and domain.json, and stays under way;
    generating again with every split writes the train frames: the same bytes as in one go."""
    whole, part = tmp_path / "whole", tmp_path / "part"
    generate("nuscenes", whole, frames=5, seed=4, val_fraction=0.4, progress=False)
    summary = generate("nuscenes", part, frames=5, seed=4, val_fraction=0.4, progress=False, splits=("val",))
    assert summary.generated == 2 and (summary.n_train, summary.n_val) == (3, 2)
    assert sorted(p.name for p in (part / "training" / "label_2").iterdir()) == ["000003.txt", "000004.txt"]
    assert (part / "ImageSets" / "train.txt").read_text().split() == ["000000", "000001", "000002"]
    assert (part / "domain.json").is_file() and json.loads((part / RECORD_NAME).read_text())["frames_requested"] == 5
    assert splits_complete(part, 5, 0.4, ("val",)) and not splits_complete(part, 5, 0.4)
    again = generate("nuscenes", part, frames=5, seed=4, val_fraction=0.4, progress=False, splits=("val",))
    assert again.generated == 0 and again.skipped == 2
    from cornerpoint3d.data.dataset import KittiLayoutDataset

    assert len(KittiLayoutDataset(part, "val")) == 2
    with pytest.raises(InputError, match="generated only in part"):
        KittiLayoutDataset(part, "train")
    assert generate("nuscenes", part, frames=5, seed=4, val_fraction=0.4, progress=False).generated == 3
    assert _digest(part) == _digest(whole) and splits_complete(part, 5, 0.4)
    assert "frames_requested" not in json.loads((part / RECORD_NAME).read_text())
    with pytest.raises(InputError, match="splits train and val, not 'test'"):
        generate("nuscenes", tmp_path / "x", frames=5, seed=4, progress=False, splits=("test",))


def test_refuses_to_mix_arguments(tmp_path):
    out = tmp_path / "o"
    generate("nuscenes", out, frames=2, seed=1, progress=False)
    with pytest.raises(InputError, match="other arguments"):
        generate("nuscenes", out, frames=2, seed=2, progress=False)
    with pytest.raises(InputError, match="other arguments"):
        generate("kitti", out, frames=2, seed=1, progress=False)
    foreign = tmp_path / "f"
    foreign.mkdir()
    (foreign / "x.txt").write_text("hello")
    with pytest.raises(InputError, match="not empty"):
        generate("nuscenes", foreign, frames=1, seed=1, progress=False)


def _match_labels(objs, calib, frame):
    boxes = calib.camera_boxes_to_lidar(objs.camera_boxes())
    for b in boxes:
        k = int(np.argmin(np.linalg.norm(frame.boxes[:, :3] - b[:3], axis=1)))
        yield b, frame.boxes[k], k


@pytest.mark.parametrize("domain", ["kitti", "nuscenes", "waymo"])
def test_labels_round_trip_through_the_calib(tmp_path, domain):
    out = tmp_path / domain
    generate(domain, out, frames=2, seed=4, progress=False)
    cfg = load_domain(domain)
    for i in range(2):
        frame = simulate_frame(cfg, frame_rng(4, i))
        objs = read_kitti_file(out / "training" / "label_2" / f"{i:06d}.txt")
        objs = objs.select(objs.name != "DontCare")
        calib = KittiCalib.from_file(out / "training" / "calib" / f"{i:06d}.txt")
        assert len(objs) > 0
        for b, truth, k in _match_labels(objs, calib, frame):
            np.testing.assert_allclose(b[:6], truth[:6], atol=2e-3)
            assert abs(np.arctan2(np.sin(b[6] - truth[6]), np.cos(b[6] - truth[6]))) < 2e-3
        # alpha is ry minus the viewing angle of the bottom centre
        expect = objs.rotation_y - np.arctan2(objs.location[:, 0], objs.location[:, 2])
        d = np.arctan2(np.sin(objs.alpha - expect), np.cos(objs.alpha - expect))
        assert np.abs(d).max() < 2e-3


def test_kitti_labels_only_in_the_camera_fov():
    cfg = load_domain("kitti")
    calib = domain_calib("kitti")
    n_out_of_view = 0
    for i in range(4):
        frame = simulate_frame(cfg, frame_rng(7, i))
        objs = frame_labels(cfg, calib, frame)
        real = objs.select(objs.name != "DontCare")
        rect = real.location
        assert (rect[:, 2] > 0).all()
        assert ((real.bbox[:, 2] > real.bbox[:, 0]) & (real.bbox[:, 3] > real.bbox[:, 1])).all()
        assert (real.bbox[:, [0, 2]] >= 0).all() and (real.bbox[:, [0, 2]] <= 1241).all()
        n_out_of_view += int((frame.boxes[:, 0] < 0).sum())
        assert len(real) < len(frame.boxes)
    assert n_out_of_view > 0  # there were objects behind the car, and none of them was labelled


def test_pseudo_camera_calib_and_placeholder_boxes():
    cfg = load_domain("waymo")
    calib = domain_calib("pseudo")
    np.testing.assert_array_equal(calib.Tr_velo_to_cam, PSEUDO_TR_VELO_TO_CAM)
    np.testing.assert_array_equal(calib.R0, np.eye(3))
    frame = simulate_frame(cfg, frame_rng(2, 0))
    objs = frame_labels(cfg, calib, frame)
    cam = objs.camera_boxes()
    keep = frame.num_points >= 1
    expected = lidar_to_pseudo_camera(frame.boxes[keep & (np.hypot(*frame.boxes[:, :2].T - frame.sensor_position[:2, None]) <= 75)])
    np.testing.assert_allclose(np.sort(cam[:, 0]), np.sort(expected[:, 0]), atol=1e-3)
    behind = objs.location[:, 2] < -3
    assert behind.any()
    np.testing.assert_array_equal(objs.bbox[behind], np.tile([0, 0, 50, 50], (behind.sum(), 1)))
    assert (objs.truncated == 0).all()


def test_occlusion_levels():
    np.testing.assert_array_equal(occlusion_levels(np.array([1.0, 0.8, 0.79, 0.4, 0.39, 0.01, 0.0])),
                                  [0, 0, 1, 1, 2, 2, 3])


def test_nuscenes_drops_boxes_without_points_kitti_keeps_some():
    cfg = load_domain("nuscenes")
    calib = domain_calib("pseudo")
    for i in range(3):
        frame = simulate_frame(cfg, frame_rng(9, i))
        objs = frame_labels(cfg, calib, frame)
        assert len(objs) == int(((frame.num_points >= 1) & (np.hypot(frame.boxes[:, 0], frame.boxes[:, 1]) <= 65)).sum())


def test_cli_generate_stats_and_errors(tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["sim", "generate", "--domain", "nuscenes", "--frames", "2", "--seed", "0", "--out", str(out),
                 "--no-progress"]) == 0
    assert main(["sim", "stats", str(out), "--json"]) == 0
    stats = json.loads(capsys.readouterr().out.split("\n", 1)[1])
    assert stats["frames"] == 2 and stats["label_counts"]["car"] > 0 and stats["vehicle_class"] == "car"
    assert [row["figure"] for row in stats["published_comparison"]][-1] == "per frame"
    assert main(["sim", "stats", str(out)]) == 0
    assert "points/frame" in capsys.readouterr().out
    assert main(["sim", "generate", "--domain", "mars", "--frames", "1", "--out", str(tmp_path / "m")]) == 1
    err = capsys.readouterr().err.strip()
    assert "unknown domain 'mars'" in err and len(err.splitlines()) == 1
    assert main(["sim", "generate", "--domain", "kitti", "--frames", "0", "--out", str(tmp_path / "z")]) == 1
    assert main(["sim", "stats", str(tmp_path / "nothing")]) == 1


def _toy_frame(num_points, unoccluded, visible):
    from cornerpoint3d.sim.frame import SimFrame

    boxes = np.array([[20.0, 0.0, -0.97, 4.0, 1.7, 1.5, 0.0],    # seen
                      [30.0, 3.0, -0.97, 4.0, 1.7, 1.5, 0.0],    # no points, no ray reaches it (too small/far)
                      [40.0, -3.0, -0.97, 4.0, 1.7, 1.5, 0.0],   # no points, every ray blocked: hidden
                      [75.0, 1.0, -0.97, 4.0, 1.7, 1.5, 0.0]])   # no points, beyond 70 m
    return SimFrame(points=np.zeros((0, 4), np.float32), boxes=boxes, names=np.array(["Car"] * 4, dtype=object),
                    num_points=np.array(num_points), visible_fraction=np.array(visible, float),
                    unoccluded_rays=np.array(unoccluded), point_owner=np.zeros(0, np.int32),
                    sensor_position=np.zeros(3))


def test_zero_point_rules_per_domain():
    frame = _toy_frame([50, 0, 0, 0], [60, 0, 30, 0], [0.9, 0.0, 0.0, 0.0])
    kitti = frame_labels(load_domain("kitti"), domain_calib("kitti"), frame)
    real = kitti.select(kitti.name == "Car")
    np.testing.assert_allclose(np.sort(real.location[:, 2]), [19.73, 29.73], atol=0.05)  # camera 0.27 m ahead
    assert list(real.occluded) == [0, 3]
    assert (kitti.name == "DontCare").sum() == 2  # the hidden one and the far one, both in the image
    nus = frame_labels(load_domain("nuscenes"), domain_calib("pseudo"), frame)
    assert len(nus) == 1 and nus.location[0, 2] == pytest.approx(20.0, abs=1e-6)
    way = frame_labels(load_domain("waymo"), domain_calib("pseudo"), frame)
    assert len(way) == 1
