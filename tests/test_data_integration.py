"""Cross-domain integration: z-shift and its inverse, class map, FOV, range filter, pipeline."""

from __future__ import annotations

import numpy as np
import pytest

from cornerpoint3d.config_schema import from_dict
from cornerpoint3d.data.dataset import KittiLayoutDataset
from cornerpoint3d.data.integration import PAPER_POINT_RANGE, DataIntegration
from cornerpoint3d.data.pipeline import (AugmentationConfig, DetectionDataset, build_pipeline, evaluation_pipeline,
                                         training_pipeline)
from cornerpoint3d.data.sample import META_APPLIED, META_Z_SHIFT, FrameSample
from cornerpoint3d.data.transforms import FovFilter, MapClasses, RangeFilter, ShiftZ
from cornerpoint3d.errors import ConfigError, InputError

from data_fixtures import REAL_KITTI, count_in_boxes, write_sim_dataset

RNG = np.random.default_rng(0)


@pytest.fixture(scope="module")
def kitti1() -> FrameSample:
    return KittiLayoutDataset(REAL_KITTI, frames=["000001"])[0]


def test_defaults_per_dataset():
    assert DataIntegration.for_dataset("kitti").z_shift == 1.6 and DataIntegration.for_dataset("kitti").fov_only
    assert DataIntegration.for_dataset("nuscenes").z_shift == 1.8
    w = DataIntegration.for_dataset("waymo")
    assert w.z_shift == 0.0 and not w.fov_only and w.point_range == PAPER_POINT_RANGE and w.point_features == 3
    with pytest.raises(InputError, match="unknown dataset/domain name 'argo'"):
        DataIntegration.for_dataset("argo")


def test_for_domain_reads_domain_json(tmp_path):
    from data_fixtures import domain_dict
    write_sim_dataset(tmp_path, 1, domain=domain_dict(name="kitti", z_shift=1.73, labels_fov_only=True))
    ds = KittiLayoutDataset(tmp_path, split="all")
    integ = DataIntegration.for_domain(ds.domain, class_names=["Car"])
    assert integ.z_shift == 1.73 and integ.fov_only and integ.dataset == "kitti"


def test_serialisation_round_trip_and_validation():
    integ = DataIntegration.for_dataset("nuscenes", class_names=["Car", "Cyclist"], min_points_in_box=1)
    d = integ.to_dict()
    import json
    assert DataIntegration.from_dict(json.loads(json.dumps(d))) == integ
    with pytest.raises(ConfigError, match="unknown key 'zshift'"):
        DataIntegration.from_dict({"zshift": 1.0})
    with pytest.raises(ConfigError, match="point_range"):
        DataIntegration.from_dict({"point_range": [0, 0, 0, -1, 1, 1]})


def test_shift_then_unshift_restores_boxes(kitti1):
    integ = DataIntegration.for_dataset("kitti", fov_only=False)
    shifted = ShiftZ(integ.z_shift)(kitti1, RNG)
    assert shifted.meta[META_Z_SHIFT] == pytest.approx(1.6)
    np.testing.assert_allclose(shifted.points[:, 2], kitti1.points[:, 2] + 1.6, atol=1e-5)
    np.testing.assert_allclose(integ.unshift_boxes(shifted.gt_boxes), kitti1.gt_boxes, atol=1e-12)
    # The ground (the most common height of nearby points) is near z = 0 after the shift.
    near = np.linalg.norm(shifted.points[:, :2], axis=1) < 20
    hist, edges = np.histogram(shifted.points[near, 2], bins=np.arange(-1.0, 3.0, 0.05))
    assert abs(edges[np.argmax(hist)]) < 0.2
    assert kitti1.points[:, 2].min() < 0  # the input is untouched
    np.testing.assert_array_equal(kitti1.points, KittiLayoutDataset(REAL_KITTI, frames=["000001"])[0].points)


def test_class_map_names():
    s = FrameSample("x", np.zeros((0, 4), np.float32), np.zeros((4, 7)),
                    np.array(["Vehicle", "vehicle.car", "motorcycle", "Sign"], dtype=object))
    out = MapClasses(DataIntegration().class_map)(s, RNG)
    assert list(out.gt_names) == ["Car", "Car", "Cyclist", "Sign"]


def test_fov_filter_on_real_frame(kitti1):
    out = FovFilter()(kitti1, RNG)
    # ~20k of ~120k KITTI points lie in the camera view; all of them are ahead of the sensor.
    assert 10_000 < len(out.points) < 30_000 and np.all(out.points[:, 0] > 0)
    uv, depth = kitti1.calib.lidar_to_image(out.points)
    assert np.all((uv >= 0) & (uv < [1242, 375])) and np.all(depth >= 0)
    assert list(out.gt_names) == ["Truck", "Car", "Cyclist"]  # labelled objects are in view
    # Objects keep all their points.
    np.testing.assert_array_equal(count_in_boxes(out.points, out.gt_boxes),
                                  count_in_boxes(kitti1.points, kitti1.gt_boxes))
    # A box behind the sensor and one far to the side are out of view and dropped.
    extra = np.array([[-10.0, 0, -1, 4, 2, 1.5, 0], [5.0, 30.0, -1, 4, 2, 1.5, 0]])
    more = kitti1.with_(gt_boxes=np.vstack([kitti1.gt_boxes, extra]),
                        gt_names=np.append(kitti1.gt_names, ["Car", "Car"]).astype(object))
    assert list(FovFilter()(more, RNG).gt_names) == ["Truck", "Car", "Cyclist"]
    # After a z-shift the filter still projects in the original frame: same points kept.
    shifted_then_fov = FovFilter()(ShiftZ(1.6)(kitti1, RNG), RNG)
    assert len(shifted_then_fov.points) == len(out.points)


def test_fov_filter_without_calib_is_input_error():
    s = FrameSample("x", np.zeros((3, 4), np.float32))
    with pytest.raises(InputError, match="needs a camera calib"):
        FovFilter()(s, RNG)


def test_range_filter_points_and_boxes():
    pts = np.array([[0, 0, 0, 1], [5, 0, 0, 1], [0, 0, 4.0, 1], [0, -5.0, 0, 1]], np.float32)
    boxes = np.array([[1, 1, 0, 2, 2, 1, 0], [4.5, 0, 0, 2, 2, 1, 0], [6, 0, 0, 2, 2, 1, 0.3]])
    s = FrameSample("x", pts, boxes, np.array(["Car"] * 3, dtype=object))
    r = (-5, -5, -2, 5, 5, 4)
    out = RangeFilter(r)(s, RNG)
    assert out.points.tolist() == [[0, 0, 0, 1], [0, -5, 0, 1]]
    assert len(out.gt_boxes) == 2
    assert len(RangeFilter(r, "any_corner")(s, RNG).gt_boxes) == 3


def test_evaluation_pipeline_on_real_kitti(kitti1):
    integ = DataIntegration.for_dataset("kitti", class_names=["Car", "Cyclist"])
    out = evaluation_pipeline(integ)(kitti1)
    assert out.points.shape[1] == 3 and list(out.gt_names) == ["Car", "Cyclist"]
    assert out.meta[META_Z_SHIFT] == pytest.approx(1.6)
    assert out.meta[META_APPLIED][:4] == ["ego_filter(2.5)", "fov_filter", "map_classes", "shift_z(1.6)"]
    lo, hi = np.array(PAPER_POINT_RANGE[:3]), np.array(PAPER_POINT_RANGE[3:])
    assert np.all((out.points >= lo) & (out.points < hi))
    np.testing.assert_allclose(integ.unshift_boxes(out.gt_boxes), kitti1.gt_boxes[1:], atol=1e-12)
    assert integ.class_index(out.gt_names).tolist() == [0, 1]


def test_training_pipeline_is_seeded_and_worker_independent(tmp_path):
    write_sim_dataset(tmp_path, 3)
    ds = KittiLayoutDataset(tmp_path, split="all")
    integ = DataIntegration.for_domain(ds.domain)
    aug = from_dict(AugmentationConfig, {"ros_range": [0.8, 0.95]})
    a = DetectionDataset(ds, training_pipeline(integ, aug), seed=7)
    b = DetectionDataset(ds, training_pipeline(integ, aug, np.random.default_rng(99)), seed=7)
    for i in (2, 0, 1):
        x, y = a[i], b[i]
        np.testing.assert_array_equal(x.points, y.points)
        np.testing.assert_array_equal(x.gt_boxes, y.gt_boxes)
    assert not np.array_equal(a.get(0, epoch=1).gt_boxes, a.get(0, epoch=0).gt_boxes)
    assert "random_object_scaling" in a[0].meta[META_APPLIED]


def test_build_pipeline_order():
    integ = DataIntegration.for_dataset("kitti")
    names = [type(t).__name__ for t in build_pipeline(integ, AugmentationConfig().build(), shuffle_points=True).transforms]
    assert names == ["EgoFilter", "FovFilter", "MapClasses", "ShiftZ", "RandomFlip", "RandomRotation", "RandomScaling",
                     "ShufflePoints", "RangeFilter", "KeepClasses", "SelectFeatures"]


def test_range_filter_mask_equals_numpys():
    """RangeFilter's compiled mask against the numpy expression it replaced: boundaries, NaN, strided views."""
    from cornerpoint3d.data.transforms import _in_range

    rng = np.random.default_rng(0)
    pts = rng.uniform(-80, 80, (50000, 4)).astype(np.float32)
    pts[::7, 2] = np.nan
    pts[::11, 0] = 38.4  # on the open upper bound
    pts[::13, 1] = -38.4  # on the closed lower bound
    lo = np.asarray([-38.4, -38.4, -2.0], np.float32)
    hi = np.asarray([38.4, 38.4, 4.0], np.float32)
    xyz = pts[:, :3]
    np.testing.assert_array_equal(_in_range(xyz, lo, hi), np.all((xyz >= lo) & (xyz < hi), axis=1))
