"""Point/info file formats: velodyne .bin, restricted pickles, Waymo processed, nuScenes, PCD."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from cornerpoint3d.data.formats.nuscenes import (INTENSITY_SCALE, devkit_box_to_array, devkit_boxes_to_arrays,
                                                 read_nuscenes_sweep)
from cornerpoint3d.data.formats.pcd import read_pcd
from cornerpoint3d.data.formats.safe_pickle import load_restricted, loads_restricted
from cornerpoint3d.data.formats.velodyne import read_points_bin, write_points_bin
from cornerpoint3d.data.formats.waymo import WaymoProcessedDataset, read_waymo_points
from cornerpoint3d.errors import InputError

from data_fixtures import REAL, count_in_boxes

NUS_DIR = REAL / "mmdetection3d"
NUS_SWEEP = NUS_DIR / "demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin"
NUS_PKL = NUS_DIR / "demo/data/nuscenes/n015-2018-07-24-11-22-45+0800.pkl"
NUS_BOXES = NUS_DIR / "derived/nuscenes/n015-2018-07-24-11-22-45+0800_LIDAR_TOP_boxes.json"


# ----------------------------------------------------------------- velodyne
def test_bin_round_trip_and_feature_count(tmp_path):
    pts = np.random.default_rng(0).normal(size=(10, 5)).astype(np.float32)
    write_points_bin(tmp_path / "a.bin", pts)
    np.testing.assert_array_equal(read_points_bin(tmp_path / "a.bin", 5), pts)
    with pytest.raises(InputError, match="not a multiple of 16 .*4 features"):
        read_points_bin(tmp_path / "a.bin", 4)  # 200 bytes / 16 is not whole


# ----------------------------------------------------------------- point width plausibility
KITTI_FULL = sorted((REAL / "kitti_object_vis/data/object/training/velodyne").glob("*.bin"))
KITTI_800 = NUS_DIR / "tests/data/kitti/training/velodyne/000000.bin"  # 800 points: 3200 floats, N x 4 and N x 5


def test_real_files_read_with_their_own_width_look_plausible():
    from cornerpoint3d.data.formats.point_checks import feature_count_warning

    assert feature_count_warning(read_points_bin(NUS_SWEEP, 5), NUS_SWEEP) is None
    for path in KITTI_FULL + [KITTI_800, NUS_DIR / "demo/data/kitti/000008.bin"]:
        assert feature_count_warning(read_points_bin(path, 4), path) is None, path


def test_a_file_read_with_the_wrong_width_gets_one_line_naming_the_likely_cause(capsys):
    from cornerpoint3d.data.formats.point_checks import warn_if_misread

    nus_as_4 = warn_if_misread(read_points_bin(NUS_SWEEP, 4), NUS_SWEEP)  # 173,440 floats divide by 4 and 5
    assert str(NUS_SWEEP) in nus_as_4 and "looks like N x 5 read as N x 4" in nus_as_4
    kitti_as_5 = warn_if_misread(read_points_bin(KITTI_800, 5), KITTI_800)
    assert str(KITTI_800) in kitti_as_5 and "looks like N x 4 read as N x 5" in kitti_as_5
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all(line.startswith("warning: ") for line in err)
    for path in KITTI_FULL:  # sizes that 5 does not divide: an error naming the file
        with pytest.raises(InputError, match="not a multiple of 20") as e:
            read_points_bin(path, 5)
        assert str(path) in str(e.value)


def test_the_point_width_follows_the_dataset_kind(tmp_path):
    from cornerpoint3d.data.dataset import KittiLayoutDataset
    from cornerpoint3d.data.formats.feature_counts import point_features_for

    assert [point_features_for(NUS_SWEEP, d) for d in ("nuscenes", "kitti", "waymo", None)] == [5, 4, 6, 4]
    root = tmp_path / "nus"
    for sub in ("velodyne", "calib", "label_2"):
        (root / "training" / sub).mkdir(parents=True)
    (root / "training/velodyne/000000.bin").write_bytes(NUS_SWEEP.read_bytes())
    (root / "training/calib/000000.txt").write_text(
        (REAL / "kitti_object_vis/data/object/training/calib/000000.txt").read_text())
    (root / "training/label_2/000000.txt").write_text("")
    assert KittiLayoutDataset(root, "all", preset="nuscenes")[0].points.shape == (34688, 5)
    assert KittiLayoutDataset(root, "all", preset="nuscenes", point_features=4).point_features == 4


# ----------------------------------------------------------------- pickles
def test_real_info_pickles_load_restricted():
    info = load_restricted(NUS_PKL)
    assert info["metainfo"]["dataset"] == "nuscenes" and len(info["data_list"][0]["instances"]) == 69
    kitti = load_restricted(NUS_DIR / "tests/data/kitti/kitti_dbinfos_train.pkl")
    assert "Pedestrian" in [str(k) for k in kitti]


class _Evil:
    def __reduce__(self):
        import os
        return (os.system, ("echo pwned",))


def test_pickle_with_foreign_globals_is_refused(tmp_path):
    p = tmp_path / "evil.pkl"
    p.write_bytes(pickle.dumps({"a": _Evil()}))
    with pytest.raises(InputError, match="not allowed") as e:
        load_restricted(p)
    assert e.value.path == str(p)
    with pytest.raises(InputError, match="not allowed"):
        loads_restricted(pickle.dumps(np.random.default_rng(0)))  # a numpy object that is not an array
    with pytest.raises(InputError, match="not a readable info pickle"):
        loads_restricted(pickle.dumps([1, 2, 3])[:-3])


# ----------------------------------------------------------------- waymo
def write_waymo_fixture(root, rng):
    seq = "segment-123_with_camera_labels"
    infos = []
    for idx in (0, 5):
        pts = np.column_stack([rng.uniform(-40, 40, (500, 2)), rng.uniform(0, 3, 500), rng.uniform(0, 5, 500),
                               rng.uniform(0, 1, 500), np.where(rng.random(500) < 0.1, 1.0, -1.0)]).astype(np.float32)
        pts[:50, :2] = rng.uniform(-1, 1, (50, 2)) + [10, 5]  # 50 points in the vehicle box (if not NLZ)
        pts[:50, 2] = rng.uniform(0.1, 1.7, 50)
        (root / "waymo_processed_data" / seq).mkdir(parents=True, exist_ok=True)
        np.save(root / "waymo_processed_data" / seq / f"{idx:04d}.npy", pts)
        boxes = np.array([[10, 5, 0.9, 4.8, 2.2, 1.8, 0.2, 1.0, 0.0], [-20, 3, 0.9, 0.9, 0.8, 1.8, 1.0, 0, 0]])
        infos.append({"point_cloud": {"num_features": 5, "lidar_sequence": seq, "sample_idx": idx},
                      "frame_id": f"{seq}_{idx:03d}", "pose": np.eye(4, dtype=np.float32),
                      "annos": {"name": np.array(["Vehicle", "Pedestrian"]), "gt_boxes_lidar": boxes,
                                "num_points_in_gt": np.array([50, 0]), "difficulty": np.array([1, 1])},
                      "num_points_of_each_lidar": [450, 20, 10, 10, 10]})
    with open(root / "waymo_infos_val.pkl", "wb") as f:
        pickle.dump(infos, f)
    return infos


def test_waymo_processed_layout(tmp_path):
    rng = np.random.default_rng(0)
    write_waymo_fixture(tmp_path, rng)
    ds = WaymoProcessedDataset(tmp_path, "waymo_infos_val.pkl")
    assert len(ds) == 2 and ds.frame_ids == ["segment-123_with_camera_labels_000",
                                             "segment-123_with_camera_labels_005"]
    s = ds[1]
    raw = np.load(tmp_path / "waymo_processed_data/segment-123_with_camera_labels/0005.npy")
    keep = raw[:, 5] == -1
    assert s.points.shape == (keep.sum(), 5) and s.points.dtype == np.float32
    np.testing.assert_allclose(s.points[:, 3], np.tanh(raw[keep, 3]), rtol=1e-6)
    np.testing.assert_array_equal(s.points[:, 4], raw[keep, 4])
    assert list(s.gt_names) == ["Vehicle", "Pedestrian"] and s.gt_boxes.shape == (2, 7)
    assert count_in_boxes(s.points, s.gt_boxes)[0] == keep[:50].sum()
    assert len(WaymoProcessedDataset(tmp_path, tmp_path / "waymo_infos_val.pkl", sampled_interval=2)) == 1


def test_waymo_bad_inputs(tmp_path):
    rng = np.random.default_rng(1)
    infos = write_waymo_fixture(tmp_path, rng)
    np.save(tmp_path / "waymo_processed_data/segment-123_with_camera_labels/0000.npy", np.zeros((5, 4), np.float32))
    with pytest.raises(InputError, match=r"expected an \(N, 6\) array"):
        WaymoProcessedDataset(tmp_path, "waymo_infos_val.pkl")[0]
    del infos[0]["point_cloud"]["sample_idx"]
    with open(tmp_path / "bad.pkl", "wb") as f:
        pickle.dump(infos, f)
    with pytest.raises(InputError, match="missing key 'sample_idx'"):
        WaymoProcessedDataset(tmp_path, "bad.pkl")
    with pytest.raises(InputError, match="not found"):
        read_waymo_points(tmp_path / "none.npy")


# ----------------------------------------------------------------- nuscenes
def nus_boxes():
    d = json.loads(NUS_BOXES.read_text())
    return np.array([b["bbox_3d"] for b in d["boxes"]]), [b["label"] for b in d["boxes"]]


def test_nuscenes_sweep_points_and_box_counts():
    pts = read_nuscenes_sweep(NUS_SWEEP)
    assert pts.shape == (34688, 5) and pts.dtype == np.float32
    assert 0 <= pts[:, 3].min() and pts[:, 3].max() <= 1.0
    raw = np.fromfile(NUS_SWEEP, np.float32).reshape(-1, 5)
    np.testing.assert_allclose(pts[:, 3], raw[:, 3] * INTENSITY_SCALE, rtol=1e-6)
    assert set(np.unique(pts[:, 4]).tolist()) <= set(range(32))
    boxes, _ = nus_boxes()
    want = np.array([int(i["num_lidar_pts"]) for i in load_restricted(NUS_PKL)["data_list"][0]["instances"]])
    got = count_in_boxes(pts, boxes)
    assert np.all(np.abs(got - want) <= np.maximum(0.1 * want, 2)), np.column_stack([got, want])


def test_nuscenes_devkit_points_and_boxes():
    pytest.importorskip("nuscenes.utils.data_classes")
    from pyquaternion import Quaternion
    from nuscenes.utils.data_classes import Box
    from nuscenes.utils.geometry_utils import points_in_box

    from cornerpoint3d.data.formats.nuscenes import array_to_devkit_boxes, devkit_points
    from cornerpoint3d.geometry.boxes import points_in_boxes

    ours = read_nuscenes_sweep(NUS_SWEEP)
    theirs = devkit_points(NUS_SWEEP)
    np.testing.assert_array_equal(theirs[:, :3], ours[:, :3])
    np.testing.assert_allclose(theirs[:, 3] * INTENSITY_SCALE, ours[:, 3], rtol=1e-6)

    boxes, labels = nus_boxes()
    # Devkit boxes as a nuScenes user has them: wlh sizes, a quaternion about +z.
    dev = [Box(center=b[:3], size=[b[4], b[3], b[5]], orientation=Quaternion(axis=[0, 0, 1], angle=b[6]), name=n)
           for b, n in zip(boxes, labels)]
    arr, names = devkit_boxes_to_arrays(dev)
    assert list(names) == labels
    d = arr - boxes
    d[:, 6] = (d[:, 6] + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(d, 0, atol=1e-9)
    # The devkit's own in-box test agrees with ours on every point and box.
    ours_mask = points_in_boxes(ours, arr)
    for k, b in enumerate(dev):
        np.testing.assert_array_equal(points_in_box(b, ours[:, :3].T.astype(np.float64)), ours_mask[:, k])
    back = np.stack([devkit_box_to_array(b) for b in array_to_devkit_boxes(arr, names)])
    np.testing.assert_allclose(back, arr, atol=1e-9)


# ----------------------------------------------------------------- pcd
def test_pcd_ascii_and_binary(tmp_path):
    pts = np.array([[1, 2, 3, 0.5], [4, 5, 6, 0.25], [-1, 0, 2, 1.0]], np.float32)
    head = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n" \
           "WIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\n"
    (tmp_path / "a.pcd").write_text(head + "DATA ascii\n" + "\n".join(" ".join(map(str, r)) for r in pts) + "\n")
    got, names = read_pcd(tmp_path / "a.pcd")
    assert names == ["x", "y", "z", "intensity"]
    np.testing.assert_array_equal(got, pts)
    (tmp_path / "b.pcd").write_bytes((head + "DATA binary\n").encode() + pts.astype("<f4").tobytes())
    np.testing.assert_array_equal(read_pcd(tmp_path / "b.pcd")[0], pts)
    # Field order other than xyz-first, an 8-bit intensity.
    rec = np.zeros(2, dtype=[("intensity", "u1"), ("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    rec["intensity"], rec["x"], rec["y"], rec["z"] = [7, 200], [1, 2], [3, 4], [5, 6]
    h2 = "FIELDS intensity x y z\nSIZE 1 4 4 4\nTYPE U F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n"
    (tmp_path / "c.pcd").write_bytes(h2.encode() + rec.tobytes())
    got, names = read_pcd(tmp_path / "c.pcd")
    assert names == ["x", "y", "z", "intensity"] and got.tolist() == [[1, 3, 5, 7], [2, 4, 6, 200]]


def test_pcd_bad_inputs(tmp_path):
    head = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 2\n"
    (tmp_path / "a.pcd").write_text(head + "DATA ascii\n1 2 3\n1 2\n")
    with pytest.raises(InputError, match="expected 3 values, got 2") as e:
        read_pcd(tmp_path / "a.pcd")
    assert e.value.line == 9
    (tmp_path / "b.pcd").write_text(head + "DATA ascii\n1 2 3\nnan 2 3\n")
    with pytest.raises(InputError, match="NaN.*use --drop-non-finite to skip them"):
        read_pcd(tmp_path / "b.pcd")
    assert len(read_pcd(tmp_path / "b.pcd", drop_non_finite=True)[0]) == 1
    (tmp_path / "c.pcd").write_text(head + "DATA binary_compressed\n")
    with pytest.raises(InputError, match="not supported"):
        read_pcd(tmp_path / "c.pcd")
    (tmp_path / "d.pcd").write_bytes((head + "DATA binary\n").encode() + b"\0" * 12)
    with pytest.raises(InputError, match="needs 24"):
        read_pcd(tmp_path / "d.pcd")


def test_nuscenes_dataset_over_a_devkit_database():
    """NuScenesDataset reads through the devkit API (get / get_sample_data); the database here is a
    two-method stand-in for ``NuScenes`` that returns real devkit Box objects for the real sweep."""
    pytest.importorskip("nuscenes.utils.data_classes")
    from cornerpoint3d.data.formats.nuscenes import NuScenesDataset, array_to_devkit_boxes
    from cornerpoint3d.data.integration import DataIntegration
    from cornerpoint3d.data.pipeline import evaluation_pipeline

    boxes, labels = nus_boxes()
    categories = {"car": "vehicle.car", "pedestrian": "human.pedestrian.adult"}
    names = [categories.get(n, "movable_object.barrier") for n in labels]

    class OneSampleDB:
        sample = [{"token": "tok0", "data": {"LIDAR_TOP": "sd0"}}]
        dataroot = str(NUS_DIR)

        def get(self, table, token):
            assert (table, token) == ("sample", "tok0")
            return self.sample[0]

        def get_sample_data(self, token):
            assert token == "sd0"
            return str(NUS_SWEEP), array_to_devkit_boxes(boxes, names), None

    ds = NuScenesDataset(OneSampleDB())
    s = ds[0]
    assert ds.frame_ids == ["tok0"] and s.points.shape == (34688, 5)
    np.testing.assert_allclose(s.gt_boxes[:, :6], boxes[:, :6], atol=1e-9)
    out = evaluation_pipeline(DataIntegration.for_dataset("nuscenes", class_names=["Car", "Pedestrian"]))(s)
    assert sorted(set(out.gt_names)) == ["Car", "Pedestrian"]
    shifted = boxes[:, :3] + [0, 0, 1.8]
    in_range = np.all((shifted >= [-75.2, -75.2, -2]) & (shifted <= [75.2, 75.2, 4]), axis=1)
    assert (out.gt_names == "Car").sum() == (in_range & (np.array(labels) == "car")).sum() >= 5
    assert out.points.shape[1] == 3
