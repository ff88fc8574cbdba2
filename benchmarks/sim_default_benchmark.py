"""Generate the default simulated benchmark and time it: kitti, nuscenes and waymo,
1,000 training + 200 validation frames each, written in the KITTI layout.

    .venv/bin/python benchmarks/sim_default_benchmark.py OUT [--frames 1200] [--workers 2] [--seed 0]

Prints the wall-clock time and the disk footprint of each domain and in total.
Rerunning with the same arguments resumes (complete frames are skipped).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cornerpoint3d.sim.config import PRESET_NAMES
from cornerpoint3d.sim.generate import generate


def folder_bytes(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--frames", type=int, default=1200)
    ap.add_argument("--val-fraction", type=float, default=200 / 1200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--domains", nargs="+", default=list(PRESET_NAMES))
    args = ap.parse_args()
    print("note: wall-clock on a shared machine")
    total_t, total_b = 0.0, 0
    for d in args.domains:
        out = Path(args.out) / d
        t0 = time.perf_counter()
        s = generate(d, out, args.frames, args.seed, args.val_fraction, args.workers, progress=False)
        dt = time.perf_counter() - t0
        b = folder_bytes(out)
        total_t += dt
        total_b += b
        print(f"{d:<10} {s.frames} frames (train {s.n_train}, val {s.n_val}, {s.generated} generated) "
              f"in {dt:7.1f} s = {s.generated / max(dt, 1e-9):5.1f} frames/s; {b / 1e9:5.2f} GB "
              f"({b / s.frames / 1e6:.2f} MB/frame)", flush=True)
    print(f"total {total_t:.1f} s ({total_t / 60:.1f} min), {total_b / 1e9:.2f} GB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
