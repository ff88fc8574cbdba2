"""The opt-in detailed scenery and reflectivity model (sim/scenery.py, sim/config_scenery.py):
foliage volumes in the ray caster, facades, street furniture, the reflectivity terms, the
version-2 defaults and determinism per seed."""

import dataclasses

import numpy as np
import pytest

from cornerpoint3d.errors import ConfigError
from cornerpoint3d.sim.config import load_domain, replace
from cornerpoint3d.sim.config_scenery import ReflectivityConfig, SceneryConfig
from cornerpoint3d.sim.frame import frame_rng, simulate_frame
from cornerpoint3d.sim.generate import domain_json
from cornerpoint3d.sim.layout import generate_scene
from cornerpoint3d.sim.raycast import NO_HIT, cast
from cornerpoint3d.sim.realism_clusters import voxel_scattering
from cornerpoint3d.sim.multipath import add_ghosts, lowest_beams
from cornerpoint3d.sim.scene import BOX, CYLINDER, PANEL, VOLUME, PrimitiveBuilder
from cornerpoint3d.sim.scenery import facade, wall

FLAT = np.array([0.0, 0.0, 100.0])  # ground 100 m below the sensor: out of range


def _detailed(domain: str = "kitti", **reflectivity) -> object:
    cfg = load_domain(domain)
    return replace(cfg, scenery=SceneryConfig(model="detailed"), reflectivity=ReflectivityConfig(**reflectivity))


def _rays(n_az: int = 400, n_el: int = 60, half_az: float = 0.2, half_el: float = 0.2):
    return np.linspace(-half_az, half_az, n_az), np.linspace(-half_el, half_el, n_el)


def test_a_volume_scatters_returns_through_its_depth_and_lets_some_rays_through():
    b = PrimitiveBuilder()
    b.add_volume(20.0, 0.0, 0.0, 2.0, 2.0, 2.0, 0.0, 0.5, 0.8, seed=7)
    prims = b.build()
    assert prims.kind[0] == VOLUME and prims.medium[0].tolist() == [0.8, 7.0]
    az, el = _rays()
    t, hit, cosi = cast(prims, FLAT, az, el, 0.0, 100.0)
    on = hit == 0
    # a solid sphere would put every return on its near surface; here they lie behind it
    d = np.stack([np.cos(el)[None] * np.cos(az)[:, None], np.cos(el)[None] * np.sin(az)[:, None],
                  np.broadcast_to(np.sin(el)[None], t.shape)], -1)
    p = d[on] * t[on][:, None]
    r = np.linalg.norm(p - [20.0, 0.0, 0.0], axis=1)
    assert (r <= 2.0 + 1e-9).all() and np.median(r) < 1.9
    depth = t[on] - (20.0 - 2.0)
    assert 0.4 < np.median(depth[np.abs(p[:, 1]) < 0.3]) < 1.5  # about the free path past the entry
    assert voxel_scattering(p) > 0.1
    # Beer-Lambert: the rays through the middle (4 m of foliage) pass about exp(-5) of the time,
    # the grazing ones often
    through = (hit == NO_HIT)
    middle = (np.abs(az)[:, None] < 0.03) & (np.abs(el)[None] < 0.03)
    assert through[middle].mean() < 0.05
    rim = np.hypot(*np.meshgrid(az, el, indexing="ij")) * 20.0
    ring = (rim > 1.85) & (rim < 1.98)
    assert 0.2 < through[ring].mean() < 0.95
    assert ((cosi[on] > 0) & (cosi[on] < 1)).all() and 0.35 < cosi[on].mean() < 0.65
    # the same seed gives the same rays, another seed others
    again = cast(prims, FLAT, az, el, 0.0, 100.0)
    np.testing.assert_array_equal(again[0], t)
    b2 = PrimitiveBuilder()
    b2.add_volume(20.0, 0.0, 0.0, 2.0, 2.0, 2.0, 0.0, 0.5, 0.8, seed=8)
    assert not np.array_equal(cast(b2.build(), FLAT, az, el, 0.0, 100.0)[0], t)


def test_a_volume_is_an_oriented_ellipsoid_and_prefiltered_by_its_larger_axis():
    b = PrimitiveBuilder()
    b.add_volume(15.0, 0.0, 0.0, 4.0, 0.5, 1.0, np.pi / 2, 0.5, 0.01, seed=3)  # long axis across the ray
    prims = b.build()
    assert prims.bev_circles()[0].tolist() == pytest.approx([15.0, 0.0, 4.0])
    az, el = _rays(half_az=0.4, half_el=0.1)
    t, hit, _ = cast(prims, FLAT, az, el, 0.0, 100.0)
    on = hit == 0
    y = (t * np.cos(el)[None] * np.sin(az)[:, None])[on]
    assert y.max() > 3.5 and y.min() < -3.5  # 4 m to each side
    assert np.abs(t[on] - 14.5).min() < 0.02 and (t[on] >= 14.5 - 1e-6).all()  # the near face is 0.5 m in


def test_a_facade_fills_its_block_with_recessed_windows():
    b = PrimitiveBuilder()
    rng = np.random.default_rng(0)
    facade(b, SceneryConfig(model="detailed"), rng, 0.0, 20.0, 0.0, 12.0, 10.0, 5.0, 0.0, 1.0, 0.5)
    prims = b.build()
    assert (prims.kind == BOX).all() and len(prims) > 6
    p = prims.params
    lo, hi = p[:, :3] - p[:, 3:6], p[:, :3] + p[:, 3:6]
    np.testing.assert_allclose(lo.min(axis=0), [-10.0, 15.0, 0.0])
    np.testing.assert_allclose(hi.max(axis=0), [10.0, 25.0, 12.0])
    # looking at the face from the street (y < 15), the windows lie deeper than the piers
    az = np.linspace(np.radians(60), np.radians(120), 600)
    el = np.radians(np.linspace(0.0, 20.0, 40))
    t, hit, _ = cast(prims, FLAT, az, el, 2.0, 100.0)
    y = (t * np.cos(el)[None] * np.sin(az)[:, None])[hit >= 0]
    recess = y.max() - y.min()
    assert 0.2 < recess < 0.7
    assert (np.abs(y - 15.0) < 1e-6).mean() > 0.2 and (y > 15.1).mean() > 0.2
    assert prims.reflectivity.min() < 0.5 == prims.reflectivity.max()  # the window plane is darker


def test_version_two_defaults_are_unchanged():
    cfg = load_domain("kitti")
    assert cfg.scenery == SceneryConfig() and cfg.reflectivity == ReflectivityConfig()
    assert "scenery" not in cfg.to_dict() and "reflectivity" not in cfg.to_dict()
    assert ReflectivityConfig().angle_factor(np.array([0.0, 1.0]), np.array([True, False])).tolist() == \
        pytest.approx([0.35, 1.0])
    scene = generate_scene(cfg, frame_rng(0, 0))
    assert not (scene.primitives.kind == VOLUME).any() and not scene.primitives.medium.any()


def test_detailed_scenery_keeps_the_objects_and_adds_volumes_and_furniture():
    base = load_domain("kitti")
    detailed = _detailed()
    assert detailed.to_dict()["scenery"]["model"] == "detailed"
    for seed in range(2):
        a = generate_scene(base, frame_rng(seed, 0))
        b = generate_scene(detailed, frame_rng(seed, 0))
        np.testing.assert_array_equal(a.boxes, b.boxes)
        np.testing.assert_array_equal(a.names, b.names)
        objects = b.primitives.owner >= 0
        np.testing.assert_array_equal(a.primitives.params[a.primitives.owner >= 0], b.primitives.params[objects])
        assert (b.primitives.kind == VOLUME).sum() > 10
        assert len(b.primitives) > len(a.primitives) + 50
        vol = b.primitives.medium[b.primitives.kind == VOLUME]
        assert (vol[:, 0] > 0).all() and len(np.unique(vol[:, 1])) == len(vol)


def test_domain_json_records_the_detailed_scenery():
    assert domain_json(_detailed(), 0, 2, 0.5)["scenery_model"] == "detailed"
    assert "scenery_model" not in domain_json(load_domain("kitti"), 0, 2, 0.5)


def test_detailed_frames_are_deterministic_per_seed():
    cfg = _detailed(paint_power=2.0, ground_texture=0.4, object_dark=0.3)
    a = simulate_frame(cfg, frame_rng(3, 1))
    b = simulate_frame(cfg, frame_rng(3, 1))
    np.testing.assert_array_equal(a.points, b.points)
    c = simulate_frame(cfg, frame_rng(4, 1))
    assert len(c.points) != len(a.points) or not np.array_equal(c.points, a.points)


def test_reflectivity_terms_move_the_intensities_as_configured():
    cfg = load_domain("kitti")
    base = simulate_frame(cfg, frame_rng(1, 0))
    obj = base.point_owner >= 0

    def run(**kw):
        f = simulate_frame(replace(cfg, reflectivity=ReflectivityConfig(**kw)), frame_rng(1, 0))
        return f, f.point_owner >= 0

    dark, dobj = run(object_dark=0.5)
    np.testing.assert_array_equal(dark.points[:, :3], base.points[:, :3])  # the geometry is the same
    assert np.median(dark.points[dobj, 3]) < 0.7 * np.median(base.points[obj, 3])
    np.testing.assert_array_equal(dark.points[~dobj, 3], base.points[~obj, 3])
    bright, bobj = run(ground=(0.6, 0.8))
    assert np.median(bright.points[~bobj, 3]) > np.median(base.points[~obj, 3]) + 0.05
    glossy = ReflectivityConfig(object_angle=(0.0, 3.0)).angle_factor(np.array([0.5, 0.5]), np.array([True, False]))
    assert glossy.tolist() == pytest.approx([0.125, 0.35 + 0.65 * 0.5])
    assert ReflectivityConfig(paint_power=3.0).paint(0.0, 0.8, 0.5) == pytest.approx(0.1)


def test_bad_sections_name_the_key(tmp_path):
    text = (tmp_path / "d.yaml")
    for section, message in (("scenery: {model: detailed, crown_free_path: [0.0, 1.0]}", "scenery"),
                             ("reflectivity: {object_dark: 1.5}", "reflectivity"),
                             ("scenery: {model: trees}", "scenery.model")):
        text.write_text("scene:\n  objects:\n    Car: {shape: car}\n" + section + "\n")
        with pytest.raises(ConfigError, match=message):
            load_domain(text)
    assert dataclasses.replace(SceneryConfig(), model="detailed").detailed


def test_a_see_through_panel_returns_from_inside_its_box_with_the_face_incidence():
    b = PrimitiveBuilder()
    b.add_volume(15.0, 0.0, 0.0, 0.05, 3.0, 1.0, 0.0, 0.4, 0.1, seed=5, panel=True)  # a fence across the rays
    prims = b.build()
    assert prims.kind[0] == PANEL and prims.bev_circles()[0, 2] == pytest.approx(np.hypot(0.05, 3.0))
    az, el = _rays(n_az=200, n_el=30, half_az=0.15, half_el=0.05)
    t, hit, cosi = cast(prims, FLAT, az, el, 0.0, 100.0)
    on = hit == 0
    x = (t * np.cos(el)[None] * np.cos(az)[:, None])[on]
    assert (x >= 14.95 - 1e-6).all() and (x <= 15.05 + 1e-6).all()
    assert 0.4 < on.mean() < 0.8  # exp(-0.1 / 0.1) of the rays pass at normal incidence
    np.testing.assert_allclose(cosi[on], (np.cos(el)[None] * np.cos(az)[:, None])[on])


def test_walls_have_gates_and_see_through_fences():
    b = PrimitiveBuilder()
    sc = SceneryConfig(model="detailed", fence_prob=0.5)
    wall(b, sc, np.random.default_rng(2), 0.0, 10.0, 0.0, 1.5, 30.0, 0.12, 0.0, 0.3)
    prims = b.build()
    kinds = set(prims.kind.tolist())
    assert kinds == {BOX, CYLINDER, PANEL}
    spans = prims.params[prims.kind != CYLINDER][:, [0, 3]]
    lo, hi = np.sort(spans[:, 0] - spans[:, 1]), np.sort(spans[:, 0] + spans[:, 1])
    assert lo.min() >= -30.0 - 1e-9 and hi.max() <= 30.0 + 1e-9
    assert (lo[1:] - hi[:-1] >= 1.0 - 1e-9).all()  # a gate of at least 1 m between the pieces
    solid = SceneryConfig(model="detailed", fence_prob=0.0)
    b2 = PrimitiveBuilder()
    wall(b2, solid, np.random.default_rng(2), 0.0, 10.0, 0.0, 1.5, 30.0, 0.12, 0.0, 0.3)
    assert set(b2.build().kind.tolist()) == {BOX}


def test_ghosts_move_the_lowest_beams_returns_below_the_road():
    rng = np.random.default_rng(0)
    n = 400
    a = np.where(np.arange(n) < 300, rng.uniform(-0.2, 0.2, n), 1.5)  # 100 returns 86 deg to the left
    e = np.full(n, np.radians(-23.0))
    r = 1.73 / np.sin(-e)
    xyz = np.column_stack([r * np.cos(e) * np.cos(a), r * np.cos(e) * np.sin(a), 1.73 + r * np.sin(e)])
    inten = np.full(n, 0.3)
    before = xyz.copy()
    add_ghosts(xyz, inten, r, a, e, np.ones(n, dtype=bool), 1.73, 20.0, np.random.default_rng(1))
    moved = np.flatnonzero((xyz != before).any(axis=1))
    assert 5 <= len(moved) <= 40 and (moved < 300).all()  # only in the cone ahead
    stretch = np.linalg.norm(xyz[moved] - [0, 0, 1.73], axis=1) / r[moved]
    assert (stretch >= 2.5).all() and (stretch <= 10.0).all()
    assert (xyz[moved, 2] < -2.5).all() and (inten[moved] == pytest.approx(0.03))
    assert lowest_beams(np.radians([-23.0, -10.0]), np.radians(np.linspace(2.0, -24.0, 64))).tolist() == [True, False]
    frame = simulate_frame(replace(load_domain("kitti"), reflectivity=ReflectivityConfig(ghosts=30.0)), frame_rng(0, 0))
    plain = simulate_frame(load_domain("kitti"), frame_rng(0, 0))
    assert (frame.points[:, 2] < -4).sum() >= (plain.points[:, 2] < -4).sum() + 10


def test_taking_many_footprints_is_taking_them_one_by_one():
    from cornerpoint3d.sim.layout import _Occupancy

    rng = np.random.default_rng(4)
    c = rng.uniform(-8, 8, (60, 2))
    rects = np.column_stack([c[:, 0] - 0.6, c[:, 0] + 0.6, c[:, 1] - 0.6, c[:, 1] + 0.6])
    one, many = _Occupancy(), _Occupancy()
    expected = [k for k in range(len(rects)) if one.try_take(rects[k])]
    assert many.take_many(rects).tolist() == expected and 0 < len(expected) < len(rects)
    np.testing.assert_array_equal(many.rects, one.rects)
