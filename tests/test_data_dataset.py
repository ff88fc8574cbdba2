"""KittiLayoutDataset on real KITTI frames and on generated sim-layout datasets."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from cornerpoint3d.data.dataset import FrameSource, KittiLayoutDataset
from cornerpoint3d.data.domain import DomainInfo
from cornerpoint3d.data.formats.velodyne import read_points_bin
from cornerpoint3d.data.sample import META_DOMAIN, META_LABELS
from cornerpoint3d.data.splits import read_frame_list, split_frames
from cornerpoint3d.errors import InputError

from data_fixtures import REAL, REAL_KITTI, count_in_boxes, domain_dict, write_sim_dataset


@pytest.fixture(scope="module")
def real() -> KittiLayoutDataset:
    return KittiLayoutDataset(REAL_KITTI, split="all")


def test_real_kitti_frames_points_and_boxes(real):
    assert isinstance(real, FrameSource)
    assert real.frame_ids == ["000000", "000001", "000002"]
    counts = {"000000": 115384, "000001": 120268, "000002": 126891}
    for s in real:
        assert s.points.dtype == np.float32 and s.points.shape == (counts[s.frame_id], 4)
        assert s.gt_boxes.shape == (len(s.gt_names), 7)
        assert "DontCare" not in list(s.gt_names)
    s1 = real[1]
    assert list(s1.gt_names) == ["Truck", "Car", "Cyclist"]
    assert list(s1.meta[META_LABELS].name).count("DontCare") == 4  # kept for evaluation
    # The README's check: the 000000 pedestrian holds ~377 points (mmdet3d's num_lidar_pts).
    n_ped = count_in_boxes(real[0].points, real[0].gt_boxes)[0]
    assert abs(int(n_ped) - 377) <= 3
    # Every labelled object of 000001 has points in it, and the LiDAR boxes map back to the label.
    assert np.all(count_in_boxes(s1.points, s1.gt_boxes) > 5)
    labels = s1.meta[META_LABELS]
    cam = labels.select(labels.name != "DontCare").camera_boxes()
    np.testing.assert_allclose(s1.calib.lidar_boxes_to_camera(s1.gt_boxes), cam, atol=1e-9)


def test_real_kitti_matches_mmdet3d_box_for_000008(tmp_path):
    """The derived 000008 label through our calib gives mmdet3d-like in-box counts (README)."""
    root = tmp_path / "k"
    src = REAL / "mmdetection3d"
    (root / "training" / "velodyne").mkdir(parents=True)
    shutil.copy(src / "demo/data/kitti/000008.bin", root / "training/velodyne/000008.bin")
    shutil.copytree(src / "derived/kitti/training/calib", root / "training/calib")
    shutil.copytree(src / "derived/kitti/training/label_2", root / "training/label_2")
    s = KittiLayoutDataset(root, split=None)[0]
    assert list(s.gt_names) == ["Car"] * 6
    ours = count_in_boxes(s.points, s.gt_boxes)
    theirs = np.array([1325, 1900, 881, 659, 55, 162])  # mmdet3d num_lidar_pts
    assert np.all(np.abs(ours - theirs) <= np.maximum(0.1 * theirs, 3))


def test_frame_list_and_explicit_frames(real, tmp_path):
    lst = tmp_path / "few.txt"
    lst.write_text("000002\n\n000000\n")
    ds = KittiLayoutDataset(REAL_KITTI, split=lst)
    assert ds.frame_ids == ["000002", "000000"]
    assert KittiLayoutDataset(REAL_KITTI, frames=["000001"]).frame_ids == ["000001"]
    with pytest.raises(InputError, match="ImageSets"):
        KittiLayoutDataset(REAL_KITTI, split="train")  # no ImageSets in this copy


def test_sim_layout_with_domain_json(tmp_path):
    boxes = write_sim_dataset(tmp_path, n_frames=3)
    train = KittiLayoutDataset(tmp_path, split="train")
    val = KittiLayoutDataset(tmp_path, split="val")
    assert train.frame_ids == ["000000", "000001"] and val.frame_ids == ["000002"]
    assert train.domain is not None and train.domain.eval_protocol == "overall"
    s = val[0]
    assert s.meta[META_DOMAIN] == "waymo"
    np.testing.assert_allclose(s.gt_boxes, boxes["000002"], atol=2e-4)  # 4-decimal label text


def test_point_features_declared_by_domain(tmp_path):
    write_sim_dataset(tmp_path, n_frames=1, features=5)
    ds = KittiLayoutDataset(tmp_path, split="all")
    assert ds.point_features == 5 and ds[0].points.shape[1] == 5
    with pytest.raises(InputError, match="point_features=4"):
        KittiLayoutDataset(tmp_path, split="all", point_features=4)


def test_domain_info_fields():
    info = DomainInfo.from_dict(domain_dict(extra_key=1))
    assert info.size_stats["Car"].mean == (4.8, 2.1, 1.8)
    assert info.extra == {"extra_key": 1}


@pytest.mark.parametrize("change, needle", [
    ({"z_shift": "1.6"}, "'z_shift' must be a finite number"),
    ({"labels_fov_only": 1}, "'labels_fov_only' must be true or false"),
    ({"eval_protocol": "nuscenes"}, "'eval_protocol' must be one of"),
    ({"points_frame": "camera"}, "'points_frame'"),
    ({"format_version": 2}, "format_version"),
    ({"point_features": 2}, "point_features"),
    ({"size_stats": {"Car": {"mean": [4, 2], "std": [1, 1, 1]}}}, "size_stats.Car.mean"),
    ({"splits": {"train": -1}}, "splits.train"),
    ({"classes": "Car"}, "'classes'"),
])
def test_bad_domain_json_field_names_file_and_key(tmp_path, change, needle):
    write_sim_dataset(tmp_path, n_frames=1, domain=domain_dict(**change))
    with pytest.raises(InputError, match=needle) as e:
        KittiLayoutDataset(tmp_path, split="all")
    assert e.value.path == str(tmp_path / "domain.json")


def test_domain_json_missing_key_and_bad_json(tmp_path):
    d = domain_dict()
    del d["z_shift"]
    write_sim_dataset(tmp_path, n_frames=1, domain=d)
    with pytest.raises(InputError, match="missing required key 'z_shift'"):
        KittiLayoutDataset(tmp_path, split="all")
    (tmp_path / "domain.json").write_text('{"name": "x",\n  oops}')
    with pytest.raises(InputError, match="not valid JSON") as e:
        KittiLayoutDataset(tmp_path, split="all")
    assert e.value.line == 2


def test_missing_files_are_named(tmp_path):
    write_sim_dataset(tmp_path, n_frames=3)
    (tmp_path / "training/calib/000001.txt").unlink()
    with pytest.raises(InputError, match="calib file of frame 000001") as e:
        KittiLayoutDataset(tmp_path, split="train")
    assert e.value.path.endswith("calib/000001.txt")
    (tmp_path / "training/label_2/000002.txt").unlink()
    with pytest.raises(InputError, match="label file of frame 000002"):
        KittiLayoutDataset(tmp_path, split="val")
    assert len(KittiLayoutDataset(tmp_path, split="val", with_labels=False)[0].gt_boxes) == 0


def test_label_without_points_file(tmp_path):
    write_sim_dataset(tmp_path, n_frames=2)
    (tmp_path / "training/velodyne/000001.bin").unlink()
    for split in ("all", "train", None):
        with pytest.raises(InputError, match="label for frame 000001 has no points file") as e:
            KittiLayoutDataset(tmp_path, split=split) if split != "train" else \
                KittiLayoutDataset(tmp_path, frames=["000000", "000001"])
        assert e.value.path.endswith("label_2/000001.txt")


def test_bad_points_file_sizes_and_nan(tmp_path):
    write_sim_dataset(tmp_path, n_frames=1)
    path = tmp_path / "training/velodyne/000000.bin"
    raw = path.read_bytes()
    path.write_bytes(raw[:-4])
    ds = KittiLayoutDataset(tmp_path, split="all")
    with pytest.raises(InputError, match="not a multiple of 16") as e:
        ds[0]
    assert e.value.path == str(path)
    pts = np.frombuffer(raw, np.float32).reshape(-1, 4).copy()
    pts[7, 1] = np.nan
    path.write_bytes(pts.tobytes())
    with pytest.raises(InputError, match="NaN or infinite.*point index 7"):
        read_points_bin(path, 4)
    with pytest.raises(InputError, match="not found"):
        read_points_bin(tmp_path / "nope.bin")


def test_bad_label_and_calib_are_located(tmp_path):
    write_sim_dataset(tmp_path, n_frames=1)
    lab = tmp_path / "training/label_2/000000.txt"
    lab.write_text(lab.read_text() + "Car 0 0 0 1 2 3 4 1.5 nan 4 1 1 10 0\n")
    with pytest.raises(InputError, match="not finite") as e:
        KittiLayoutDataset(tmp_path, split="all")[0]
    assert e.value.line == 3
    cal = tmp_path / "training/calib/000000.txt"
    cal.write_text("P2: 1 2 3\n")
    with pytest.raises(InputError, match="P2"):
        KittiLayoutDataset(tmp_path, split="all", with_labels=False)[0]


def test_split_files(tmp_path):
    p = tmp_path / "s.txt"
    p.write_text("000001\n000001\n")
    with pytest.raises(InputError, match="listed twice") as e:
        read_frame_list(p)
    assert e.value.line == 2
    p.write_text("../etc\n")
    with pytest.raises(InputError, match="not a valid frame id"):
        read_frame_list(p)
    train, val = split_frames([f"{i:06d}" for i in range(10)], 0.3, seed=1)
    assert len(val) == 3 and not set(train) & set(val) and split_frames(train + val, 0.3, 1) == (train, val)
