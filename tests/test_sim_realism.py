"""The simulated `kitti` domain stays close to the real KITTI frames in tests/data/real
(bands derived from those frames; see cornerpoint3d.sim.realism.compare and benchmarks/sim_realism.py)."""

from pathlib import Path

import numpy as np
import pytest

from cornerpoint3d.sim.config import load_domain
from cornerpoint3d.sim.realism import (compare, format_checks, frame_metrics, kitti_frame_metrics,
                                       simulated_frame_metrics, summarize)

REAL_ROOT = Path(__file__).parent / "data/real/kitti_object_vis/data/object"
REAL_IDS = ("000000", "000001", "000002")


@pytest.fixture(scope="module")
def real():
    return [kitti_frame_metrics(REAL_ROOT, i) for i in REAL_IDS]


@pytest.fixture(scope="module")
def sim():
    cfg = load_domain("kitti")
    return [simulated_frame_metrics(cfg, 2024, i) for i in range(24)]


def test_real_reference_figures(real):
    # Guards the reference itself: the fixture frames hold what the bands were derived from.
    s = summarize(real)
    assert 115_000 < s.points_mean < 127_000
    assert -1.75 < s.ground_height < -1.6
    assert len(s.car_points) == 2 and s.near_half_share > 0.95


def test_sim_kitti_within_real_bands(real, sim):
    checks = compare(real, sim)
    failed = [c.name for c in checks if not c.ok]
    assert not failed, "simulated kitti drifted from the real frames:\n" + format_checks(checks)


def test_near_half_holds_most_car_points(sim):
    s = summarize(sim)
    assert s.near_half_share >= 0.85
    assert (s.car_points > 0).mean() > 0.9


def test_compare_detects_drift(real, sim):
    # A sensor 0.5 m lower moves the ground out of its band: the check can fail.
    shifted = []
    for f in sim:
        g = f.ground_height + 0.5
        shifted.append(type(f)(f.points, [z + 0.5 for z in f.z_percentiles], g, f.intensity_mean, f.cars))
    assert not {c.name: c.ok for c in compare(real, shifted)}["ground height (m)"]
    few = [type(f)(f.points // 2, f.z_percentiles, f.ground_height, f.intensity_mean, f.cars) for f in sim]
    assert not {c.name: c.ok for c in compare(real, few)}["points/frame"]


def test_frame_metrics_on_a_toy_cloud():
    pts = np.zeros((1000, 4), dtype=np.float32)
    pts[:, 0] = np.linspace(6, 19, 1000)
    pts[:, 2] = -1.7
    box = np.array([[10.0, 0.0, -1.0, 4.0, 2.0, 1.5, 0.0]])
    m = frame_metrics(pts, box, ["Car"])
    assert m.ground_height == pytest.approx(-1.7, abs=0.011)
    assert m.cars[0].points > 0
