"""Compare the simulated `kitti` domain with real KITTI frames (by default those in tests/data/real).

    .venv/bin/python benchmarks/sim_realism.py [--frames 40] [--seed 0] [--domain kitti] [--real-root DIR ...]
                                               [--sim-root DIR]

Prints two tables of real and simulated figures with their tolerance bands and whether each
lies in its band: the sensor and scene figures (points per frame, z percentiles, ground height,
points on a car against distance, near-half share of car points; see
cornerpoint3d.sim.realism.compare) and where the simulation differs from real KITTI (car parts,
face coverage, plan-view corners, above-ground clusters, intensities; see
cornerpoint3d.sim.realism_gap), then the figures that fail against the simulator version's
list of known failures.

The real frames are every labelled frame of each ``--real-root`` (a dataset in the KITTI layout),
by default of the fixtures present among tests/data/real/kitti_object_vis and
tests/data/real/kitti_tiny_3d. The simulated frames are frames 0..N-1 of the seed, simulated in
memory (of ``--domain``: a preset name or a domain YAML file, by default ``kitti``), or every frame
of ``--sim-root`` (a folder written by ``cornerpoint3d sim generate``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import List, Sequence

import numpy as np

from cornerpoint3d.errors import ConfigError, InputError
from cornerpoint3d.sim.config import load_domain
from cornerpoint3d.sim.generate import SIMULATOR_VERSION
from cornerpoint3d.sim.realism import compare, format_checks, labelled_frame_metrics, summarize
from cornerpoint3d.sim.realism_frames import LabelledFrame, existing_roots, read_kitti_frames, simulated_frame
from cornerpoint3d.sim.realism_gap import EXPECTED_FAILURES, GapFrame, compare_gap, gap_frame_metrics

FIXTURES = Path(__file__).resolve().parents[1] / "tests/data/real"
REAL_ROOTS = (FIXTURES / "kitti_object_vis/data/object", FIXTURES / "kitti_tiny_3d")


def _shown(root: Path) -> str:
    """A root as the user knows it: below tests/data/real for a fixture, else as given."""
    try:
        return str(root.resolve().relative_to(FIXTURES))
    except ValueError:
        return str(root)


def _quartiles(values: np.ndarray) -> str:
    v = values[np.isfinite(values)]
    return " ".join(f"{q:7.2f}" for q in np.percentile(v, (25, 50, 75))) if len(v) else "      -"


def print_cluster_distributions(real: Sequence[GapFrame], sim: Sequence[GapFrame]) -> None:
    print("\nabove-ground clusters, quartiles 25/50/75            real                     sim")
    for name in ("points", "length", "height", "scattering"):
        r = np.array([getattr(c, name) for f in real for c in f.clusters], dtype=np.float64)
        s = np.array([getattr(c, name) for f in sim for c in f.clusters], dtype=np.float64)
        print(f"  {name:<12}{'':28}{_quartiles(r)}   {_quartiles(s)}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40, help="simulated frames (without --sim-root)")
    ap.add_argument("--seed", type=int, default=0, help="simulation seed (without --sim-root)")
    ap.add_argument("--real-root", type=Path, action="append", default=None,
                    help="a real dataset in the KITTI layout (repeatable; default: the fixtures present)")
    ap.add_argument("--sim-root", type=Path, default=None, help="a simulated dataset written by `sim generate`")
    ap.add_argument("--domain", default="kitti", help="the simulated domain (without --sim-root): a preset or a YAML file")
    args = ap.parse_args()
    missing = [r for r in args.real_root or () if r not in existing_roots([r])]
    if missing:
        ap.error(f"{missing[0]}: no training/label_2 folder: not a dataset in the KITTI layout")
    roots = existing_roots(args.real_root or REAL_ROOTS)
    if not roots:
        ap.error("no real dataset with training/label_2 among the real roots")
    real: List[LabelledFrame] = read_kitti_frames(roots)
    if args.sim_root is not None:
        try:
            sim = read_kitti_frames([args.sim_root])
        except InputError as e:
            ap.error(str(e))
        sim_what = f"every frame of {args.sim_root}"
    else:
        try:
            cfg = load_domain(args.domain)
        except (InputError, ConfigError) as e:
            ap.error(str(e))
        sim = [simulated_frame(cfg, args.seed, i) for i in range(args.frames)]
        sim_what = f"frames 0-{args.frames - 1} of seed {args.seed}"
    print(f"real KITTI frames: {len(real)} from {', '.join(_shown(r) for r in roots)}; "
          f"simulated {args.domain if args.sim_root is None else 'domain'} ({sim_what}): {len(sim)}")
    real_m, sim_m = [labelled_frame_metrics(f) for f in real], [labelled_frame_metrics(f) for f in sim]
    print(format_checks(compare(real_m, sim_m)))
    r, s = summarize(real_m), summarize(sim_m)
    print("\nz percentiles 5/25/50/75/95 (m):  real " + " ".join(f"{v:.2f}" for v in r.z_percentiles)
          + "   sim " + " ".join(f"{v:.2f}" for v in s.z_percentiles))
    print(f"intensity mean: real {r.intensity_mean:.3f}  sim {s.intensity_mean:.3f}")
    a, b = s.points_fit()
    n0 = int(((s.car_occluded == 0) & (s.car_points > 0)).sum())
    print(f"sim fit over unoccluded cars: points = exp({a:.2f}) * d^-{b:.2f}  ({n0} of {len(s.car_distance)} labelled cars)")

    real_g, sim_g = [gap_frame_metrics(f) for f in real], [gap_frame_metrics(f) for f in sim]
    checks = compare_gap(real_g, sim_g)
    print("\nwhere the simulation differs from real KITTI (cornerpoint3d.sim.realism_gap)")
    print(format_checks(checks))
    print_cluster_distributions(real_g, sim_g)
    print("\nfailing figures, largest gap (|sim - real| / tolerance) first")
    for c in sorted((c for c in checks if not c.ok and np.isfinite(c.gap)), key=lambda c: -c.gap / c.tolerance):
        print(f"  {c.gap / c.tolerance:5.1f}  {c.name}")
    failed = sorted(c.name for c in checks if not c.ok)
    known = sorted(EXPECTED_FAILURES.get(SIMULATOR_VERSION, frozenset()))
    print(f"\nfailing: {len(failed)} of {len(checks)}; simulator version {SIMULATOR_VERSION} is known to fail "
          f"{len(known)} (realism_gap.EXPECTED_FAILURES, measured on the 14 real fixture frames against "
          f"frames 0-39 of seed 0)")
    for name in sorted(set(failed) ^ set(known)):
        print(f"  {'newly failing' if name in failed else 'now passing'}: {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
