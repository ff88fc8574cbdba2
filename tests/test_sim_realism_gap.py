"""Where the simulated `kitti` domain differs from real KITTI (cornerpoint3d.sim.realism_gap):
the figures on hand-made point sets, the comparison's tolerance, and the simulator version's
list of known failures held exact against the real frames of tests/data/real."""

from pathlib import Path

import numpy as np
import pytest

from cornerpoint3d.geometry.boxes import from_local
from cornerpoint3d.sim.config import load_domain
from cornerpoint3d.sim.generate import SIMULATOR_VERSION
from cornerpoint3d.sim.realism_cars import (car_parts, car_points_local, corner_sharpness, face_coverage,
                                            sensor_local)
from cornerpoint3d.sim.realism_clusters import above_ground_clusters, connected_cells, local_ground, voxel_scattering
from cornerpoint3d.sim.realism_frames import existing_roots, read_kitti_frames, simulated_frame
from cornerpoint3d.sim.realism_gap import (EXPECTED_FAILURES, FIGURES, GapFrame, compare_gap, gap_frame_metrics,
                                           mean_and_se)
from cornerpoint3d.sim.realism_cars import CarParts
from cornerpoint3d.sim.realism_intensity import intensity_masks, intensity_quartiles

FIXTURES = Path(__file__).parent / "data/real"
REAL_ROOTS = (FIXTURES / "kitti_object_vis/data/object", FIXTURES / "kitti_tiny_3d")
BOX = np.array([10.0, 5.0, -0.95, 4.0, 1.8, 1.5, 0.3])


def _world(local_xyzb: np.ndarray, box: np.ndarray = BOX) -> np.ndarray:
    """Points given in the box frame with z measured from the box bottom, as (N, 4) world points."""
    p = np.asarray(local_xyzb, dtype=np.float64).copy()
    p[:, 2] -= box[5] / 2
    return np.c_[from_local(p, box), np.zeros(len(p))]


def _local(points: np.ndarray, box: np.ndarray = BOX) -> np.ndarray:
    return car_points_local(points, box)


def test_car_parts_shares_and_density():
    end = np.tile([1.8, 0.0, 0.5], (10, 1))
    side_low = np.tile([0.0, 0.9, 0.5], (30, 1))
    side_up = np.tile([0.0, 0.9, 1.2], (20, 1))
    ground = np.tile([0.0, 0.0, 0.05], (15, 1))  # under the body: not the car's
    outside = np.tile([2.6, 0.0, 0.5], (15, 1))  # 0.6 m beyond the front
    local = _local(_world(np.vstack([end, side_low, side_up, ground, outside])))
    assert len(local) == 60
    parts = car_parts(local, BOX)
    assert parts.end_share == pytest.approx(10 / 60)
    assert parts.upper_share == pytest.approx(20 / 60)
    # 20 points over 0.6 m of height against 40 over 0.8 m (0.1 m to 0.9 m)
    assert parts.upper_density == pytest.approx((20 / 0.6) / (40 / 0.8))
    assert car_parts(local[:29], BOX) is None


def _front_face(depth: float = 0.05, top: float = 1.5) -> np.ndarray:
    y, z = np.meshgrid(np.arange(-0.9, 0.9001, 0.05), np.arange(0.1, top + 1e-9, 0.05))
    return np.c_[np.full(y.size, 2.0 - depth), y.ravel(), z.ravel()]


def test_face_coverage_counts_the_faces_facing_the_sensor():
    sensor = np.array([12.0, 0.0])  # straight ahead of the front face: the sides face away
    full = face_coverage(_local(_world(_front_face())), BOX, sensor)
    assert (full.upper, full.lower) == (1.0, 1.0)
    no_glass = face_coverage(_local(_world(_front_face(top=0.85))), BOX, sensor)
    assert no_glass.upper == 0.0 and no_glass.lower == 1.0
    deep = face_coverage(_local(_world(_front_face(depth=0.6))), BOX, sensor)
    assert (deep.upper, deep.lower) == (0.0, 0.0)
    # seen from the left, only the left side counts: the front face's points cover nothing there
    side = face_coverage(_local(_world(_front_face())), BOX, np.array([0.0, 12.0]))
    assert (side.upper, side.lower) == (0.0, 0.0)


def _l_shape(inset: float, radius: float, step: float = 0.02) -> np.ndarray:
    """The visible L of a car seen from its front-left (box frame), faces ``inset`` inside the
    label, the corner rounded with ``radius`` (0: sharp), at two heights of the body."""
    xe, ys = 2.0 - inset, 0.9 - inset
    end = np.c_[np.full(int((ys - radius + 0.9) / step) + 1, xe), np.arange(-0.9, ys - radius + 1e-9, step)]
    side = np.c_[np.arange(-2.0, xe - radius + 1e-9, step), np.full(int((xe - radius + 2.0) / step) + 1, ys)]
    bev = [end, side]
    if radius > 0:
        a = np.linspace(0.0, np.pi / 2, int(radius * np.pi / 2 / step) + 1)
        bev.append(np.c_[xe - radius + radius * np.cos(a), ys - radius + radius * np.sin(a)])
    bev = np.vstack(bev)
    return np.vstack([np.c_[bev, np.full(len(bev), z)] for z in (0.4, 0.7)])


def test_corner_of_a_sharp_box():
    local = _local(_world(_l_shape(0.0, 0.0)))
    c = corner_sharpness(local, BOX, np.array([12.0, 8.0]))
    assert c.end_offset == pytest.approx(0.0, abs=1e-6) and c.side_offset == pytest.approx(0.0, abs=1e-6)
    assert c.rounding < 0.01 and c.label_gap < 0.01
    assert c.fill == pytest.approx(1.0, abs=0.1)


def test_corner_of_a_rounded_car():
    local = _local(_world(_l_shape(0.1, 0.5)))
    c = corner_sharpness(local, BOX, np.array([12.0, 8.0]))
    assert c.end_offset == pytest.approx(0.1, abs=1e-6) and c.side_offset == pytest.approx(0.1, abs=1e-6)
    assert c.rounding == pytest.approx(0.5 * (np.sqrt(2) - 1), abs=0.01)
    assert c.label_gap == pytest.approx(0.6 * np.sqrt(2) - 0.5, abs=0.01)
    assert c.fill < 0.8


def test_corner_needs_an_l_in_view():
    local = _local(_world(_l_shape(0.0, 0.0)))
    assert corner_sharpness(local, BOX, np.array([12.0, 0.0])) is None  # head-on: one face
    assert corner_sharpness(local[:10], BOX, np.array([12.0, 8.0])) is None  # too few points
    assert sensor_local(BOX, (10.0 + 3 * np.cos(0.3), 5.0 + 3 * np.sin(0.3))) == pytest.approx([3.0, 0.0])


def test_connected_cells_are_eight_connected():
    cells = np.array([[0, 0], [0, 1], [1, 2], [5, 5], [3, 0], [4, 0]])
    lab = connected_cells(cells)
    assert lab[0] == lab[1] == lab[2]
    assert len({lab[0], lab[3], lab[4]}) == 3 and lab[4] == lab[5]
    # a long zigzag is one component (the label must travel its whole length)
    snake = [(i, j) for i in range(0, 40, 2) for j in range(30)] + [(i, 29 if i % 4 == 1 else 0) for i in range(1, 39, 2)]
    cut = np.array([c for c in snake if c != (1, 29)])  # the first row's link removed
    assert len(set(connected_cells(cut).tolist())) == 2
    snake = np.array(snake)
    assert len(set(connected_cells(snake).tolist())) == 1


def _ground(slope: float = 0.0) -> np.ndarray:
    x, y = np.meshgrid(np.arange(1.0, 40.0, 0.25), np.arange(-25.0, 25.0, 0.25))
    return np.c_[x.ravel(), y.ravel(), -1.7 + slope * x.ravel(), np.zeros(x.size)]


def test_local_ground_follows_a_slope():
    g = _ground(0.02)
    # a hedge standing 0.5 m to 2 m above the ground at x = 20 m (ground -1.3 m there)
    wall = np.array([[20.0, y, -1.3 + z, 0.0] for y in np.arange(0, 3, 0.1) for z in np.arange(0.5, 2.0, 0.1)])
    pts = np.vstack([g, wall])
    ground = local_ground(pts)
    assert np.abs(ground[:len(g)] - g[:, 2]).max() < 0.1
    height = pts[len(g):, 2] - ground[len(g):]
    assert np.abs(height - (wall[:, 2] + 1.3)).max() < 0.1


def test_clusters_tell_a_wall_from_foliage():
    rng = np.random.default_rng(0)
    wall = np.array([[15.0, y, z, 0.0] for y in np.arange(-2, 2.001, 0.05) for z in np.arange(-1.4, 0.3001, 0.05)])
    ball = rng.normal(size=(600, 3))
    ball = ball / np.linalg.norm(ball, axis=1, keepdims=True) * rng.uniform(0, 1, (600, 1)) ** (1 / 3) * 1.5
    tree = np.c_[ball + [20.0, -8.0, 0.5], np.zeros(len(ball))]
    pts = np.vstack([_ground(), wall, tree])
    height = pts[:, 2] - local_ground(pts)
    clusters = sorted(above_ground_clusters(pts, height, np.zeros((0, 7))), key=lambda c: c.length, reverse=True)
    assert len(clusters) == 2
    w, t = clusters
    assert w.points == len(wall) and w.length == pytest.approx(4.0, abs=0.01)
    assert w.height == pytest.approx(np.percentile(wall[:, 2] + 1.7, 95), abs=0.01)
    assert w.scattering < 0.01 < 0.1 < t.scattering
    assert voxel_scattering(wall[:, :3]) < 0.01 < 0.1 < voxel_scattering(tree[:, :3])
    assert np.isnan(voxel_scattering(wall[:7, :3]))
    # a labelled box over the wall takes its points out
    box = np.array([[15.0, 0.0, -0.55, 1.0, 5.0, 2.0, 0.0]])
    assert len(above_ground_clusters(pts, height, box)) == 1


def test_intensity_by_category():
    g = _ground()
    g[:, 3] = 0.2
    car = _world(np.c_[np.full(200, 2.0), np.linspace(-0.9, 0.9, 200), np.linspace(0.2, 1.4, 200)])
    car[:, 3] = np.linspace(0.0, 0.4, 200)
    wall = np.array([[15.0, y, z, 0.7] for y in np.arange(-2, 2.001, 0.1) for z in np.arange(-1.0, 0.3, 0.1)])
    pts = np.vstack([g, car, wall])
    height = pts[:, 2] - local_ground(pts)
    masks = intensity_masks(pts, height, BOX[None], ["Car"])
    assert masks["car"].sum() == 200 and masks["background"].sum() == len(wall)
    q = intensity_quartiles(pts[:, 3], masks)
    assert q["car"] == pytest.approx([0.1, 0.2, 0.3], abs=1e-9)
    assert q["ground"] == pytest.approx([0.2] * 3) and q["background"] == pytest.approx([0.7] * 3)
    assert np.isnan(intensity_quartiles(pts[:, 3], {**masks, "car": masks["car"] & (pts[:, 3] < 0.02)})["car"]).all()


def _frames(end_shares, n_frames: int = 4):
    frames = [GapFrame() for _ in range(n_frames)]
    for k, v in enumerate(end_shares):
        frames[k % n_frames].parts.append(CarParts(v, 0.3, 0.5))
    return frames


def test_compare_gap_tolerance():
    rng = np.random.default_rng(1)
    shares = rng.uniform(0.4, 0.8, 200)
    same = {c.name: c for c in compare_gap(_frames(shares), _frames(shares))}
    assert [c for c in same] == [f[0] for f in FIGURES]
    assert same["car end share"].ok and same["car upper share"].ok
    assert not same["corner fill"].ok and same["corner fill"].band == "no sample"  # nothing to check: fails
    near = {c.name: c.ok for c in compare_gap(_frames(shares), _frames(shares + 0.04))}
    far = {c.name: c for c in compare_gap(_frames(shares), _frames(shares + 0.2))}
    assert near["car end share"] and not far["car end share"].ok
    assert far["car end share"].gap == pytest.approx(0.2) and far["car end share"].tolerance == 0.05
    # few real samples widen the band beyond the floor: 2 standard errors of the difference
    few = {c.name: c for c in compare_gap(_frames(shares[:3]), _frames(shares + 0.06))}
    m, se, n = mean_and_se(shares[:3])
    assert n == 3 and few["car end share"].band.startswith(f"[{m - 2 * np.hypot(se, mean_and_se(shares)[1]):.3f}")


def test_mean_and_se():
    m, se, n = mean_and_se(np.array([1.0, 3.0, np.nan]))
    assert (m, n) == (2.0, 2) and se == pytest.approx(np.sqrt(2) / np.sqrt(2))
    assert mean_and_se(np.array([np.nan]))[2] == 0


@pytest.fixture(scope="module")
def real():
    roots = existing_roots(REAL_ROOTS)
    return roots, [gap_frame_metrics(f) for f in read_kitti_frames(roots)]


def test_gap_figures_on_the_real_frames(real):
    roots, frames = real
    sim = [gap_frame_metrics(simulated_frame(load_domain("kitti"), 2024, i)) for i in range(4)]
    checks = compare_gap(frames, sim)
    assert [c.name for c in checks] == [f[0] for f in FIGURES]
    assert all(len(f.clusters) > 0 for f in frames) and sum(len(f.parts) for f in frames) >= 1
    assert all(np.isfinite(f.intensity["ground"]).all() for f in frames)
    assert all(c.real and c.sim and c.band for c in checks)


def test_expected_failures_name_figures():
    assert SIMULATOR_VERSION in EXPECTED_FAILURES
    names = {f[0] for f in FIGURES}
    assert all(failures <= names for failures in EXPECTED_FAILURES.values())


@pytest.mark.slow
def test_known_failures_are_exact(real):
    roots, frames = real
    if len(roots) < len(REAL_ROOTS):
        pytest.skip("the known failures are measured on every real fixture of tests/data/real")
    cfg = load_domain("kitti")
    sim = [gap_frame_metrics(simulated_frame(cfg, 0, i)) for i in range(40)]
    failed = {c.name for c in compare_gap(frames, sim) if not c.ok}
    expected = EXPECTED_FAILURES[SIMULATOR_VERSION]
    assert failed - expected == set(), f"newly failing (fix the simulator or record them): {sorted(failed - expected)}"
    assert expected - failed == set(), f"now passing, remove from EXPECTED_FAILURES: {sorted(expected - failed)}"
