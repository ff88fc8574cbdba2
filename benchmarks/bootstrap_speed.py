"""Speed of the bootstrap intervals: CPU seconds of ``bootstrap_ap`` and ``bootstrap_difference``.

Two test outputs of one target (``cornerpoint3d test --out``: ``ground_truth/`` and
``predictions/``, A's labels for both as a report pairs them) are loaded once; then B's AP
intervals and the paired interval of ``B - A`` are computed at one level with ``--replicates``,
the four metrics of the report tables, after a short warm-up that compiles the kernels. With
``--baseline REV`` the same runs with git revision REV's package (a temporary worktree), the
two alternating over ``--rounds``, and the ratio of the medians is printed with whether both
give the same intervals (a digest of each).

    .venv/bin/python benchmarks/bootstrap_speed.py runs/study_paper/tests/A__sim-kitti \\
        runs/study_paper/tests/B__sim-kitti --baseline HEAD --rounds 2
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import List, Optional

from baseline_tree import worktree

ROOT = Path(__file__).resolve().parents[1]

#: run in a child with the package of one tree on PYTHONPATH: prints CPU seconds and a digest
_TIME_BOOTSTRAP = (
    "import hashlib, json, sys, time; from pathlib import Path; "
    "from cornerpoint3d.metrics.loading import load_frameset; from cornerpoint3d.metrics.config import EvalConfig; "
    "from cornerpoint3d.metrics.bootstrap import bootstrap_ap, bootstrap_difference, interval_table_json; "
    "a, b, reps = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]); "
    "proto = json.loads((a / 'summary.json').read_text())['protocol']; "
    "level = 'moderate' if proto == 'kitti' else 'overall'; "
    "cfg = EvalConfig(protocol=proto, classes=('Car',), metrics=('bev', '3d', 'cs_bev', 'cs_abs')); "
    "fa = load_frameset(a / 'ground_truth', a / 'predictions'); fb = load_frameset(a / 'ground_truth', b / 'predictions'); "
    "bootstrap_difference(fa, fb, cfg, 5, levels=[level]); "
    "t = time.process_time(); ap = bootstrap_ap(fb, cfg, reps, levels=[level]); t_ap = time.process_time() - t; "
    "t = time.process_time(); d = bootstrap_difference(fa, fb, cfg, reps, levels=[level]); "
    "t_diff = time.process_time() - t; "
    "digest = hashlib.sha256(json.dumps([interval_table_json(ap), interval_table_json(d)], sort_keys=True).encode()); "
    "print(json.dumps({'ap': t_ap, 'difference': t_diff, 'frames': len(fa.frame_ids), "
    "'digest': digest.hexdigest()[:12]}))")


def time_bootstrap(src: Path, a: Path, b: Path, replicates: int) -> dict:
    """One timing with the package of ``src``."""
    out = subprocess.run([sys.executable, "-c", _TIME_BOOTSTRAP, str(a), str(b), str(replicates)], check=True,
                         env=dict(os.environ, PYTHONPATH=str(src)), stdout=subprocess.PIPE, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _summary(name: str, runs: List[dict]) -> str:
    ap = statistics.median(r["ap"] for r in runs)
    diff = statistics.median(r["difference"] for r in runs)
    return f"{name}: bootstrap_ap {ap:.2f} s CPU, bootstrap_difference {diff:.2f} s CPU; intervals {runs[0]['digest']}"


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("a", type=Path, help="test output A (its labels are both's)")
    p.add_argument("b", type=Path, help="test output B of the same target")
    p.add_argument("--replicates", type=int, default=1000, help="replicates of each interval (default 1000)")
    p.add_argument("--rounds", type=int, default=1, help="timings of each tree, alternating")
    p.add_argument("--baseline", default=None, metavar="REV", help="also time git revision REV, side by side")
    args = p.parse_args(argv)
    for folder in (args.a, args.b):
        if not (folder / "summary.json").is_file():
            raise SystemExit(f"{folder}: not a test output (no summary.json)")
    a, b = args.a.resolve(), args.b.resolve()
    with worktree(args.baseline, "bootstrap_speed_base_") as base:
        now: List[dict] = []
        old: List[dict] = []
        for _ in range(args.rounds):
            now.append(time_bootstrap(ROOT / "src", a, b, args.replicates))
            if base is not None:
                old.append(time_bootstrap(base / "src", a, b, args.replicates))
        print(f"{now[0]['frames']} frames, {args.replicates} replicates, median of {args.rounds}")
        print(_summary("this checkout", now))
        if base is not None:
            print(_summary(args.baseline, old))
            total_now = statistics.median(r["ap"] + r["difference"] for r in now)
            total_old = statistics.median(r["ap"] + r["difference"] for r in old)
            print(f"speed-up {total_old / total_now:.1f}x; the same intervals: {old[0]['digest'] == now[0]['digest']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
