"""The simulated domains label and size their vehicles as the real datasets do (issue 10).

Generation is seeded, so these checks are deterministic: they fail when a change of the
simulator or the presets moves a domain's vehicle statistics outside the tolerance of
``sim.stats.TOLERANCE`` around the published figures.
"""

import numpy as np
import pytest

from cornerpoint3d.sim.generate import generate
from cornerpoint3d.sim.stats import (PUBLISHED_VEHICLE_STATS, TOLERANCE, DatasetStats, compare_with_published,
                                     dataset_stats)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """30 frames of each built-in domain (about 10 s in all)."""
    root = tmp_path_factory.mktemp("gap")
    return {d: dataset_stats(generate(d, root / d, frames=30, seed=0, progress=False).out)
            for d in PUBLISHED_VEHICLE_STATS}


@pytest.mark.parametrize("domain", sorted(PUBLISHED_VEHICLE_STATS))
def test_vehicle_sizes_and_counts_match_the_published_figures(generated, domain):
    stats = generated[domain]
    assert stats.vehicle_class == PUBLISHED_VEHICLE_STATS[domain].label
    failed = [row for row in stats.published_comparison if not row["ok"]]
    assert stats.published_comparison and not failed, failed


def test_waymo_vehicles_are_a_wide_mixture_and_kitti_cars_are_small(generated):
    w, k = generated["waymo"], generated["kitti"]
    # Waymo's Vehicle spans motorcycles to buses; KITTI's Car is one narrow class.
    p5, p95 = np.array(w.vehicle_size_percentiles["p5"]), np.array(w.vehicle_size_percentiles["p95"])
    assert p95[0] - p5[0] > 2.0 and w.vehicle_size_std[1] > 2 * k.vehicle_size_std[1]
    assert w.vehicle_size_mean[1] - k.vehicle_size_mean[1] > 0.4  # the W->K width gap of the paper's SN


def test_comparison_flags_a_figure_outside_tolerance():
    pub = PUBLISHED_VEHICLE_STATS["kitti"]
    off = 1.0 + 2 * TOLERANCE["mean"]
    stats = DatasetStats(frames=10, points_per_frame={}, label_counts={"Car": 38}, labels_per_frame={"Car": 3.8},
                         domain="kitti", vehicle_class="Car", vehicle_size_mean=[pub.mean[0] * off, *pub.mean[1:]],
                         vehicle_size_std=list(pub.std), vehicle_size_percentiles={}, occlusion_histogram=[0] * 4)
    rows = {row["figure"]: row["ok"] for row in compare_with_published(stats, pub)}
    assert rows.pop("l mean") is False and all(rows.values())
