"""Compare the simulated `kitti` domain with the real KITTI frames in tests/data/real.

    .venv/bin/python benchmarks/sim_realism.py [--frames 40] [--seed 0]

Prints the real and simulated figures (points per frame, z percentiles, ground
height, points on a car against distance, near-half share of car points) and
whether each lies in its tolerance band (see cornerpoint3d.sim.realism.compare).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cornerpoint3d.sim.config import load_domain
from cornerpoint3d.sim.realism import (compare, format_checks, kitti_frame_metrics, simulated_frame_metrics,
                                       summarize)

REAL_ROOT = Path(__file__).resolve().parents[1] / "tests/data/real/kitti_object_vis/data/object"
REAL_IDS = ("000000", "000001", "000002")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    real = [kitti_frame_metrics(REAL_ROOT, i) for i in REAL_IDS]
    cfg = load_domain("kitti")
    sim = [simulated_frame_metrics(cfg, args.seed, i) for i in range(args.frames)]
    print(f"real KITTI frames: {', '.join(REAL_IDS)}; simulated kitti frames: {args.frames} (seed {args.seed})")
    print(format_checks(compare(real, sim)))
    r, s = summarize(real), summarize(sim)
    print("\nz percentiles 5/25/50/75/95 (m):  real " + " ".join(f"{v:.2f}" for v in r.z_percentiles)
          + "   sim " + " ".join(f"{v:.2f}" for v in s.z_percentiles))
    print(f"intensity mean: real {r.intensity_mean:.3f}  sim {s.intensity_mean:.3f}")
    print("real cars (distance m, points): " + ", ".join(f"({d:.1f}, {n})" for d, n in zip(r.car_distance, r.car_points)))
    a, b = s.points_fit()
    n0 = int(((s.car_occluded == 0) & (s.car_points > 0)).sum())
    print(f"sim fit over unoccluded cars: points = exp({a:.2f}) * d^-{b:.2f}  ({n0} of {len(s.car_distance)} labelled cars)")
    bins = [0, 10, 20, 30, 40, 50, 60, 80]
    for lo, hi in zip(bins, bins[1:]):
        m = (s.car_distance >= lo) & (s.car_distance < hi)
        m0 = m & (s.car_occluded == 0)
        if m.any():
            print(f"  sim cars {lo:>2}-{hi:<2} m: {m.sum():>4}  median points {np.median(s.car_points[m]):>7.0f}"
                  f"   unoccluded {m0.sum():>4}  median {np.median(s.car_points[m0]) if m0.any() else float('nan'):>7.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
