"""Ray caster: first hits only (far faces get nothing), prefilter == brute force, exact ground, the
ground after the primitives == the ground first."""

import numpy as np
import pytest

from cornerpoint3d.sim.config import load_domain
from cornerpoint3d.sim.frame import frame_rng
from cornerpoint3d.sim.layout import generate_scene
from cornerpoint3d.sim.raycast import GROUND_HIT, NO_HIT, cast, unoccluded_counts
from cornerpoint3d.sim.scene import BOX, Ground, PrimitiveBuilder
from cornerpoint3d.sim.shapes import car_parts

SENSOR_Z = 1.73
AZ = np.linspace(-np.pi, np.pi, 1800, endpoint=False) + 1e-4
EL = np.radians(np.linspace(2.0, -24.0, 64))


def _hit_points(t, hit, az=AZ):
    j, i = np.nonzero(hit >= 0)
    r = t[j, i]
    ce = np.cos(EL[i])
    return np.column_stack([r * ce * np.cos(az[j]), r * ce * np.sin(az[j]), SENSOR_Z + r * np.sin(EL[i])]), hit[j, i]


def _car_scene(x=12.0, y=0.0, yaw=0.0):
    b = PrimitiveBuilder()
    b.add_parts(car_parts(4.0, 1.7, 1.5), x, y, 0.0, yaw, 0.5, owner=0)
    return b.build()


@pytest.mark.parametrize("x,y,yaw", [(12.0, 0.0, 0.0), (10.0, 4.0, 0.7), (-8.0, -6.0, 2.5)])
def test_every_hit_face_faces_the_sensor(x, y, yaw):
    prims = _car_scene(x, y, yaw)
    t, hit, _ = cast(prims, Ground().packed(), AZ, EL, SENSOR_Z, 120.0)
    pts, idx = _hit_points(t, hit)
    assert len(pts) > 100
    sensor = np.array([0.0, 0.0, SENSOR_Z])
    for p, k in zip(pts, idx):
        cx, cy, cz, hx, hy, hz, c, s = prims.params[k]
        d = p - np.array([cx, cy, cz])
        local = np.array([d[0] * c + d[1] * s, -d[0] * s + d[1] * c, d[2]])
        axis = int(np.argmax(np.abs(local) / np.array([hx, hy, hz])))
        normal_local = np.zeros(3)
        normal_local[axis] = np.sign(local[axis])
        normal = np.array([normal_local[0] * c - normal_local[1] * s, normal_local[0] * s + normal_local[1] * c,
                           normal_local[2]])
        assert normal @ (sensor - p) > 0  # a face turned away from the sensor never gets a point


def test_far_faces_of_a_car_get_no_points():
    # End-on car straight ahead: its front face (+x, far from the sensor) must stay empty.
    prims = _car_scene(15.0, 0.0, 0.0)
    t, hit, _ = cast(prims, Ground().packed(), AZ, EL, SENSOR_Z, 120.0)
    pts, idx = _hit_points(t, hit)
    on_car = pts[idx >= 0]
    local_x = on_car[:, 0] - 15.0
    assert (local_x < -1.99).sum() > 20          # the rear face, turned to the sensor
    assert (local_x > 1.99).sum() == 0           # the front face: occluded by the car itself
    assert np.mean(local_x < 0) > 0.9            # the near half holds the points


def test_sector_prefilter_matches_brute_force():
    cfg = load_domain("kitti")
    scene = generate_scene(cfg, frame_rng(3, 0))
    g = scene.ground.packed()
    t1, h1, c1 = cast(scene.primitives, g, AZ[::3], EL, SENSOR_Z, 120.0, n_sectors=720)
    t2, h2, c2 = cast(scene.primitives, g, AZ[::3], EL, SENSOR_Z, 120.0, n_sectors=1)
    np.testing.assert_array_equal(h1, h2)
    np.testing.assert_allclose(t1, t2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c1, c2, rtol=0, atol=1e-12)


@pytest.mark.parametrize("domain", ["kitti", "waymo"])
def test_the_ground_after_the_primitives_gives_the_same_first_hits(domain):
    """A wave of amplitude 1e9 and zero wave number and phase adds exactly 0 to the ground's
    height, but leaves its range unbounded: the caster then intersects the ground first."""
    scene = generate_scene(load_domain(domain), frame_rng(5, 0))
    g = scene.ground.packed()
    assert len(g) > 3  # the domain's ground has waves
    first = np.concatenate([g, [1e9, 0.0, 0.0, 0.0]])
    for z in (SENSOR_Z, SENSOR_Z + 0.5):
        t1, h1, c1 = cast(scene.primitives, g, AZ[::2], EL, z, 120.0)
        t2, h2, c2 = cast(scene.primitives, first, AZ[::2], EL, z, 120.0)
        assert (h1 == GROUND_HIT).sum() > 10000 and (h1 >= 0).sum() > 10000
        np.testing.assert_array_equal(h1, h2)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(c1, c2)


def test_flat_ground_is_hit_exactly():
    from cornerpoint3d.sim.scene import Primitives

    empty = PrimitiveBuilder().build()
    assert isinstance(empty, Primitives) and len(empty) == 0
    t, hit, cosi = cast(empty, Ground().packed(), AZ[:10], EL, SENSOR_Z, 200.0)
    down = (EL < 0) & (SENSOR_Z / np.sin(np.abs(EL)) < 200.0)  # reaches the ground within range
    assert (hit[:, down] == GROUND_HIT).all() and (hit[:, ~down] == NO_HIT).all()
    np.testing.assert_allclose(t[:, down], np.broadcast_to(SENSOR_Z / np.sin(-EL[down]), t[:, down].shape), rtol=1e-12)
    np.testing.assert_allclose(cosi[:, down], np.broadcast_to(np.sin(-EL[down]), cosi[:, down].shape), rtol=1e-12)


def test_tilted_ground_and_range_limit():
    g = Ground(slope_x=0.02)
    t, hit, _ = cast(PrimitiveBuilder().build(), g.packed(), np.array([0.0]), EL, SENSOR_Z, 50.0)
    pts, _ = _hit_points(np.where(hit == GROUND_HIT, t, -1), np.where(hit == GROUND_HIT, 0, -1), np.array([0.0]))
    assert len(pts) > 30
    np.testing.assert_allclose(pts[:, 2], 0.02 * pts[:, 0], atol=1e-9)
    assert (t[hit == GROUND_HIT] < 50.0).all()


def test_pole_hits_lie_on_its_near_surface():
    b = PrimitiveBuilder()
    b.add_cylinder(8.0, 1.0, -0.1, 6.0, 0.2, 0.5)
    prims = b.build()
    t, hit, _ = cast(prims, Ground().packed(), AZ, EL, SENSOR_Z, 120.0)
    pts, idx = _hit_points(t, hit)
    pole = pts[idx == 0]
    assert len(pole) > 10
    radial = np.hypot(pole[:, 0] - 8.0, pole[:, 1] - 1.0)
    np.testing.assert_allclose(radial, 0.2, atol=1e-9)
    # Nearer to the sensor than the axis: the back of the pole gets nothing.
    assert (np.hypot(pole[:, 0], pole[:, 1]) < np.hypot(8.0, 1.0)).all()


def test_occluder_lowers_the_visible_fraction():
    b = PrimitiveBuilder()
    b.add_parts(car_parts(4.0, 1.7, 1.5), 20.0, 0.0, 0.0, 0.0, 0.5, owner=0)
    prims_alone = b.build()
    b.add_box(10.0, 0.5, 1.0, 0.5, 0.6, 1.0, 0.0, 0.3)  # a box between the sensor and the car
    prims = b.build()
    alone = unoccluded_counts(prims, 1, AZ, EL, SENSOR_Z, 0.0, 120.0)
    assert alone[0] == unoccluded_counts(prims_alone, 1, AZ, EL, SENSOR_Z, 0.0, 120.0)[0]
    for p, expect_full in ((prims_alone, True), (prims, False)):
        t, hit, _ = cast(p, Ground().packed(), AZ, EL, SENSOR_Z, 120.0)
        first = np.isin(hit, np.flatnonzero(p.owner == 0)).sum()
        assert (first == alone[0]) == expect_full
        assert first <= alone[0]
    assert (prims.kind == BOX).all()
