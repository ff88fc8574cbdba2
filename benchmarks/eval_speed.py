"""Speed and peak memory of our KITTI evaluator on a KITTI-val-sized set.

Builds (or reuses) a synthetic set of 3769 frames, ~9 objects and ~12
detections per frame (``kitti_synth.py``), then times ``python -m cornerpoint3d
eval --protocol kitti`` for all four metrics (bev, 3d, cs_bev, cs_abs; R11 and
R40; easy/moderate/hard), each run in a fresh child process:

* the first run uses an empty numba cache directory, so it includes the JIT
  compilation ("cold");
* the next ``--runs`` runs reuse that cache ("warm"); their median is reported;
* the same for ``bev,3d`` only, the like-for-like figure against the devkit;
* peak memory is the child's own ``ru_maxrss``.

With ``--devkit PATH`` the official C++ devkit is timed on the same files (it
always computes 2D, AOS, BEV and 3D for Car, Pedestrian, Cyclist) and the ratio
is printed.

Usage::

    python benchmarks/eval_speed.py [--data DIR] [--runs 3] [--devkit /tmp/kitti_devkit/evaluate_object_3d]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from compare_devkit import ours_command
from devkit_runner import run_devkit
from kitti_synth import SynthConfig, generate_kitti_set
from proc_timing import ProcResult, run_measured

ALL_METRICS = ("bev", "3d", "cs_bev", "cs_abs")


@dataclass
class Timing:
    label: str
    cold: ProcResult
    warm: List[ProcResult]

    @property
    def warm_median(self) -> float:
        return statistics.median(r.seconds for r in self.warm) if self.warm else float("nan")

    @property
    def peak_mib(self) -> float:
        return max([self.cold.maxrss_mib] + [r.maxrss_mib for r in self.warm])


def _check(proc: ProcResult, what: str) -> ProcResult:
    if proc.returncode != 0:
        raise RuntimeError(f"{what} failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
    return proc


def time_ours(data: Path, metrics: Sequence[str], runs: int, work: Path) -> Timing:
    """One cold run (empty numba cache) and ``runs`` warm runs, each in a fresh process."""
    cache = Path(tempfile.mkdtemp(prefix="numba_cache_", dir=work))
    env: Dict[str, str] = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    cmd = ours_command(data, work / "ours.json", metrics)
    label = ",".join(metrics)
    cold = _check(run_measured(cmd, env=env), f"ours ({label}, cold)")
    warm = [_check(run_measured(cmd, env=env), f"ours ({label}, warm)") for _ in range(runs)]
    return Timing(label, cold, warm)


def ensure_data(data: Optional[Path], frames: int, seed: int, work: Path) -> Path:
    if data is not None and (data / "split.txt").is_file():
        print(f"reusing {data}")
        return data
    out = data if data is not None else work / "kitti_val_synth"
    summary = generate_kitti_set(out, SynthConfig(frames=frames, gt_per_frame=9.0, det_per_frame=12.0, seed=seed))
    print(summary.describe())
    return out


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=None, help="reuse (or create) the set here; default: a temp dir")
    p.add_argument("--frames", type=int, default=3769)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--runs", type=int, default=3, help="warm runs per configuration (median reported)")
    p.add_argument("--devkit", type=Path, default=None, help="the official devkit binary, to time side by side")
    p.add_argument("--devkit-runs", type=int, default=1, help="devkit runs (median reported)")
    p.add_argument("--skip-bev3d", action="store_true", help="do not time the bev,3d-only configuration")
    a = p.parse_args(argv)
    if a.runs < 1 or a.frames < 1 or a.devkit_runs < 1:
        p.error("--runs, --devkit-runs and --frames must be positive")
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="cp3d_speed_") as tmp:
        work = Path(tmp)
        try:
            data = ensure_data(a.data, a.frames, a.seed, work)
            startup = _check(run_measured([sys.executable, "-m", "cornerpoint3d", "eval", "--help"]), "eval --help")
            timings = [time_ours(data, ALL_METRICS, a.runs, work)]
            if not a.skip_bev3d:
                timings.append(time_ours(data, ("bev", "3d"), a.runs, work))
            devs = [run_devkit(a.devkit, data) for _ in range(a.devkit_runs)] if a.devkit else []
        except (RuntimeError, FileNotFoundError, ValueError) as e:
            print(f"eval_speed: error: {e}", file=sys.stderr)
            return 1
    n = len((data / "split.txt").read_text().split()) if a.data else a.frames
    print(f"\n{n} frames; each figure is one fresh process (interpreter start + imports + file reading "
          f"+ evaluation); `eval --help` alone takes {startup.seconds:.2f} s")
    print(f"load average before/after: {load_before[0]:.2f} / {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} CPUs (timings are wall clock)")
    print(f"{'configuration':<54}{'cold s':>8}{'warm median s':>15}{'warm runs s':>22}{'peak MiB':>10}")
    for t in timings:
        runs = " ".join(f"{r.seconds:.2f}" for r in t.warm)
        print(f"{'ours ' + t.label + ' (R11+R40, 3 difficulties)':<54}{t.cold.seconds:>8.2f}"
              f"{t.warm_median:>15.2f}{runs:>22}{t.peak_mib:>10.1f}")
    if devs:
        dev_median = statistics.median(d.proc.seconds for d in devs)
        runs = " ".join(f"{d.proc.seconds:.2f}" for d in devs)
        print(f"{'devkit 2D+AOS+BEV+3D, 3 classes (C++ -O2)':<54}{'':>8}{dev_median:>15.2f}{runs:>22}"
              f"{max(d.proc.maxrss_mib for d in devs):>10.1f}")
        for t in timings:
            print(f"devkit / ours({t.label}): {dev_median / t.warm_median:.2f}x (warm), "
                  f"{dev_median / t.cold.seconds:.2f}x (cold)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
