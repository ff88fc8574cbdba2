"""Throughput of a study on a CPU: one run of N processes at a time against N runs side by side.

``cornerpoint3d study run --jobs N`` trains N runs at once, one process each; without it a
study trains one run at a time, its processes splitting each batch. This script times both
for a recipe, on the same data, right after each other: the median seconds per iteration of
the N-process run and of each of the N concurrent single-process runs, and how many more
iterations per hour the side-by-side runs complete (``N x s/it of the one run / s/it of
each side-by-side run``).

    .venv/bin/python benchmarks/study_jobs_speed.py --data data/speed/waymo
    .venv/bin/python benchmarks/study_jobs_speed.py --data data/speed/waymo \\
        --recipe configs/cpu/centerpoint-edgehead_sim-waymo.yaml --init checkpoints/centerpoint_sim-waymo.pt
    .venv/bin/python benchmarks/study_jobs_speed.py --data data/speed/waymo --set 'data.augmentation.ros_range=[0.7, 0.95]'
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import List, Sequence

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train_speed import ROOT, logged_seconds, timing_config  # noqa: E402


def _command(config: Path, run_dir: Path, iterations: int, processes: int, extra: Sequence[str]) -> List[str]:
    return [sys.executable, "-m", "cornerpoint3d", "train", str(config), "--out", str(run_dir),
            "--iterations", str(iterations), "--processes", str(processes), "--threads", "1", *extra]


def timed_runs(config: Path, iterations: int, warmup: int, runs: int, processes: int,
               extra: Sequence[str]) -> List[float]:
    """Median s/it after ``warmup`` of each of ``runs`` concurrent trainings of ``processes`` processes."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    with tempfile.TemporaryDirectory(prefix="study_jobs_") as tmp:
        dirs = [Path(tmp) / f"run{i}" for i in range(runs)]
        procs = [subprocess.Popen(_command(config, d, iterations, processes, extra), env=env, cwd=tmp,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for d in dirs]
        for p in procs:
            _, err = p.communicate()
            if p.returncode != 0:
                raise RuntimeError(f"a timed run failed:\n{err[-3000:]}")
        return [statistics.median(logged_seconds(d)[warmup:]) for d in dirs]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", required=True, help="simulated training set (KITTI layout with domain.json)")
    parser.add_argument("--recipe", default="configs/cpu/centerpoint_sim-waymo.yaml")
    parser.add_argument("--jobs", type=int, default=2, help="runs side by side = processes of the one run")
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--window", type=int, default=50)
    parser.add_argument("--rounds", type=int, default=2, help="alternating measurements of each side")
    parser.add_argument("--init", default=None, help="a stage-two recipe's first stage")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    args = parser.parse_args()

    extra: List[str] = ["--data", str(Path(args.data).resolve())]
    if args.init:
        extra += ["--init", str(Path(args.init).resolve())]
    for s in args.set:
        extra += ["--set", s]
    with tempfile.TemporaryDirectory(prefix="study_jobs_cfg_") as tmp:
        config = timing_config(ROOT / "src", (ROOT / args.recipe).resolve(), args.data, Path(tmp) / "recipe.yaml")
        iterations = args.warmup + args.window
        together, apart = [], []
        for _ in range(args.rounds):
            together += timed_runs(config, iterations, args.warmup, 1, args.jobs, extra)
            apart += timed_runs(config, iterations, args.warmup, args.jobs, 1, extra)
    one = statistics.median(together)
    side = statistics.median(apart)
    print(f"{args.recipe} {' '.join(args.set)}")
    print(f"  1 run of {args.jobs} processes:     {one:.3f} s/it  (rounds: {', '.join(f'{t:.3f}' for t in together)})")
    print(f"  {args.jobs} runs of 1 process at once: {side:.3f} s/it each  "
          f"(runs: {', '.join(f'{t:.3f}' for t in apart)})")
    print(f"  iterations per hour, side by side / one at a time: {args.jobs * one / side:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
