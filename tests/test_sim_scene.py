"""Scene generator and shapes: tight label boxes, points inside their object's box, no overlaps."""

import numpy as np
import pytest
from shapely.geometry import Polygon

from cornerpoint3d.geometry.boxes import corners_bev, points_in_boxes
from cornerpoint3d.sim.config import load_domain, replace
from cornerpoint3d.sim.frame import frame_rng, simulate_scene
from cornerpoint3d.sim.layout import generate_scene
from cornerpoint3d.sim.shapes import MIRROR_OVERHANG, SHAPE_BUILDERS, shape_parts


@pytest.mark.parametrize("shape", sorted(SHAPE_BUILDERS))
@pytest.mark.parametrize("size", [(3.9, 1.6, 1.5), (0.8, 0.6, 1.7), (10.0, 2.6, 3.3)])
def test_shape_parts_span_exactly_the_label_box(shape, size):
    l, w, h = size
    p = shape_parts(shape, l, w, h)
    lo = p[:, :3] - p[:, 3:6]
    hi = p[:, :3] + p[:, 3:6]
    np.testing.assert_allclose(lo.min(0), [-l / 2, -w / 2, 0.0], atol=1e-12)
    np.testing.assert_allclose(hi.max(0), [l / 2, w / 2, h], atol=1e-12)
    assert (p[:, 3:6] > 0).all()
    assert len(p) >= 3  # more than a box


@pytest.mark.parametrize("shape", sorted(MIRROR_OVERHANG))
def test_mirrors_stand_out_beyond_the_body_sides_only(shape):
    l, w, h = 4.5, 1.8, 1.6
    o = MIRROR_OVERHANG[shape]
    p = shape_parts(shape, l, w, h, o)
    lo, hi = p[:, :3] - p[:, 3:6], p[:, :3] + p[:, 3:6]
    np.testing.assert_allclose(lo.min(0), [-l / 2, -w / 2 - o, 0.0], atol=1e-12)
    np.testing.assert_allclose(hi.max(0), [l / 2, w / 2 + o, h], atol=1e-12)
    outside = (lo[:, 1] < -w / 2 - 1e-12) | (hi[:, 1] > w / 2 + 1e-12)
    assert outside.sum() == 2  # the two mirrors, nothing else
    np.testing.assert_array_equal(shape_parts("pedestrian", 0.8, 0.6, 1.7, 0.2), shape_parts("pedestrian", 0.8, 0.6, 1.7))


def test_car_cabin_is_narrower_and_shorter_than_the_body():
    body, cabin = shape_parts("car", 4.0, 1.7, 1.5)[:2]
    assert cabin[3] < body[3] and cabin[4] < body[4]
    assert cabin[2] > body[2]


@pytest.mark.parametrize("domain", ["kitti", "waymo"])
def test_objects_do_not_overlap_and_sit_on_the_ground(domain):
    cfg = load_domain(domain)
    for seed in range(3):
        scene = generate_scene(cfg, frame_rng(seed, 0))
        polys = [Polygon(c) for c in corners_bev(scene.boxes)]
        for a in range(len(polys)):
            for b in range(a + 1, len(polys)):
                assert polys[a].intersection(polys[b]).area < 1e-9
        bottoms = scene.boxes[:, 2] - scene.boxes[:, 5] / 2
        np.testing.assert_allclose(bottoms, scene.ground.height(scene.boxes[:, 0], scene.boxes[:, 1]), atol=1e-9)


@pytest.mark.parametrize("domain", ["kitti", "waymo"])
def test_every_object_point_lies_in_its_label_box(domain):
    """Waymo labels include the mirrors: every point is inside. KITTI's exclude them: only mirror
    returns (a few, at most one overhang beyond the sides) lie outside."""
    cfg = load_domain(domain)
    cfg = replace(cfg, sensor=replace(cfg.sensor, range_noise_std=0.0))
    scene = generate_scene(cfg, frame_rng(5, 0))
    frame = simulate_scene(cfg, scene, frame_rng(5, 1))
    on_object = frame.point_owner >= 0
    rows, owners = np.flatnonzero(on_object), frame.point_owner[on_object]
    inside = points_in_boxes(frame.points, frame.boxes, margin=1e-4)[rows, owners]  # float32: ~4e-6 m at 60 m
    assert on_object.sum() > 500
    if cfg.labels.mirrors == "include":
        assert inside.all()
    else:
        assert 0 < (~inside).sum() < 0.02 * len(inside)
        grown = points_in_boxes(frame.points, frame.boxes, margin=max(MIRROR_OVERHANG.values()) + 1e-4)
        assert grown[rows, owners].all()
    np.testing.assert_array_equal(np.bincount(frame.point_owner[on_object], minlength=len(frame.boxes)),
                                  frame.num_points)


@pytest.mark.parametrize("domain, vehicle_labels", [("kitti", {"Car", "Van", "Truck"}),
                                                     ("nuscenes", {"car", "truck", "bus"}),
                                                     ("waymo", {"Vehicle"})])
def test_each_domain_labels_vehicles_with_its_dataset_taxonomy(domain, vehicle_labels):
    cfg = load_domain(domain)
    names = set()
    for seed in range(12):
        names |= set(generate_scene(cfg, frame_rng(seed, 0)).names.tolist())
    assert vehicle_labels <= names
    assert names <= set(cfg.class_names)
    assert not {"Van", "Truck", "van", "suv", "pickup"} & names - vehicle_labels


def test_size_stats_are_the_moments_of_the_count_weighted_mixture():
    cfg = load_domain("waymo")
    entries = [v for k, v in cfg.scene.objects.items() if cfg.label_of(k) == "Vehicle"]
    assert len(entries) >= 5
    rng = np.random.default_rng(0)
    w = np.array([e.count_mean for e in entries])
    k = rng.choice(len(entries), 400_000, p=w / w.sum())
    mu = np.array([e.size_mean for e in entries])[k]
    sd = np.array([e.size_std for e in entries])[k]
    draws = rng.normal(mu, sd)
    stats = cfg.size_stats()["Vehicle"]
    np.testing.assert_allclose(stats["mean"], draws.mean(0), atol=0.01)
    np.testing.assert_allclose(stats["std"], draws.std(0), atol=0.01)


def test_headings_follow_the_streets():
    cfg = load_domain("kitti")
    yaws = []
    for seed in range(5):
        scene = generate_scene(cfg, frame_rng(seed, 0))
        vehicles = np.isin(scene.names, ["Car", "Van", "Truck"])
        yaws.append(scene.boxes[vehicles, 6])
    yaw = np.concatenate(yaws)
    # Modulo 90 degrees (main and cross streets), vehicles are within ~10 degrees of a street axis.
    off = np.abs(((yaw + np.pi / 4) % (np.pi / 2)) - np.pi / 4)
    assert np.mean(off < np.radians(10)) > 0.95
