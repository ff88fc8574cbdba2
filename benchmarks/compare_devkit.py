"""Compare our KITTI evaluator with the official C++ devkit on the same files.

Runs the devkit (see ``devkit_runner``) and ``python -m cornerpoint3d eval
--protocol kitti`` on ``DIR/{label_2, results/data, split.txt}`` (as written by
``kitti_synth.py``) and prints every class x metric x difficulty x (R11, R40)
side by side. Exit status 1 if any pair differs by more than ``--tol``
percentage points (default 0.01) or if a figure exists on one side only.

Usage::

    python benchmarks/kitti_synth.py --frames 300 --seed 3 --out /tmp/s3
    python benchmarks/compare_devkit.py --devkit /tmp/kitti_devkit/evaluate_object_3d --data /tmp/s3
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from devkit_runner import DIFFICULTIES, RECALLS, APKey, DevkitRun, run_devkit
from proc_timing import ProcResult, run_measured

DEFAULT_METRICS = ("bev", "3d")


def ours_command(data_dir: Path, json_out: Path, metrics: Sequence[str],
                 python: str = sys.executable) -> List[str]:
    """The CLI call that evaluates ``data_dir`` with our KITTI protocol."""
    d = Path(data_dir)
    return [python, "-m", "cornerpoint3d", "eval", "--gt", str(d / "label_2"), "--pred", str(d / "results" / "data"),
            "--split", str(d / "split.txt"), "--protocol", "kitti", "--metrics", ",".join(metrics),
            "--json", str(json_out)]


def parse_ours_json(obj: dict, metrics: Sequence[str]) -> Dict[APKey, float]:
    """``{"results": {cls: {metric: {"R40": {difficulty: ap}}}}}`` -> {APKey: ap}."""
    out: Dict[APKey, float] = {}
    for cls, per_metric in obj["results"].items():
        for metric in metrics:
            for recall in RECALLS:
                table = per_metric.get(metric, {}).get(recall, {})
                for diff in DIFFICULTIES:
                    if diff in table and table[diff] is not None:
                        out[APKey(cls, metric, recall, diff)] = float(table[diff])
    return out


@dataclass
class OursRun:
    ap: Dict[APKey, float]
    proc: ProcResult


def run_ours(data_dir: Path, metrics: Sequence[str] = DEFAULT_METRICS,
             env: Optional[Dict[str, str]] = None) -> OursRun:
    with tempfile.TemporaryDirectory(prefix="cp3d_eval_") as tmp:
        json_out = Path(tmp) / "ours.json"
        proc = run_measured(ours_command(data_dir, json_out, metrics), env=env)
        if proc.returncode != 0:
            raise RuntimeError(f"our evaluator failed (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
        return OursRun(parse_ours_json(json.loads(json_out.read_text()), metrics), proc)


@dataclass
class Comparison:
    """Side-by-side figures; ``None`` where one side has no value."""

    rows: List[tuple]  # (APKey, ours or None, devkit or None)
    max_abs_diff: float
    one_sided: List[APKey]

    def worst(self) -> Optional[tuple]:
        both = [r for r in self.rows if r[1] is not None and r[2] is not None]
        return max(both, key=lambda r: abs(r[1] - r[2])) if both else None


def compare(ours: Dict[APKey, float], devkit: Dict[APKey, float], metrics: Sequence[str]) -> Comparison:
    """Pair the figures of the devkit's classes (Car, Pedestrian, Cyclist) for ``metrics``.

    A class the devkit skipped (it evaluates a class only if it was detected at
    least once) must then have AP 0 on our side, or be absent.
    """
    dev_classes = ("Car", "Pedestrian", "Cyclist")
    rows, one_sided, worst = [], [], 0.0
    for cls in dev_classes:
        for metric in metrics:
            for recall in RECALLS:
                for diff in DIFFICULTIES:
                    key = APKey(cls, metric, recall, diff)
                    o, d = ours.get(key), devkit.get(key)
                    if d is None and (o is None or o == 0.0):
                        continue
                    rows.append((key, o, d))
                    if o is None or d is None:
                        one_sided.append(key)
                    elif not (math.isfinite(o) and math.isfinite(d)):
                        worst = math.inf  # a NaN/inf on either side is a disagreement
                    else:
                        worst = max(worst, abs(o - d))
    return Comparison(rows, worst, one_sided)


def format_table(cmp: Comparison) -> str:
    lines = [f"{'class':<11}{'metric':<7}{'difficulty':<11}"
             f"{'R11 ours':>10}{'R11 devkit':>12}{'|d|':>10}{'R40 ours':>11}{'R40 devkit':>12}{'|d|':>10}"]
    by_cell: Dict[tuple, Dict[str, tuple]] = {}
    for key, o, d in cmp.rows:
        by_cell.setdefault((key.cls, key.metric, key.difficulty), {})[key.recall] = (o, d)
    fmt = lambda v: "-" if v is None else f"{v:.4f}"
    for (cls, metric, diff), per in by_cell.items():
        cells = []
        for recall in RECALLS:
            o, d = per.get(recall, (None, None))
            delta = "-" if o is None or d is None else f"{abs(o - d):.6f}"
            cells.append(f"{fmt(o):>10}{fmt(d):>12}{delta:>10}" if recall == "R11" else
                         f"{fmt(o):>11}{fmt(d):>12}{delta:>10}")
        lines.append(f"{cls:<11}{metric:<7}{diff:<11}" + "".join(cells))
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--devkit", type=Path, required=True, help="the built evaluate_object_3d binary")
    p.add_argument("--data", type=Path, required=True, help="DIR with label_2/, results/data/, split.txt")
    p.add_argument("--metrics", default=",".join(DEFAULT_METRICS), help="comma list among bev,3d")
    p.add_argument("--tol", type=float, default=0.01, help="allowed |ours - devkit| in AP percentage points")
    p.add_argument("--keep", type=Path, default=None, help="keep the devkit's staged files and outputs here")
    a = p.parse_args(argv)
    metrics = [m.strip() for m in a.metrics.split(",") if m.strip()]
    bad = [m for m in metrics if m not in ("bev", "3d")]
    if bad:
        p.error(f"--metrics: the devkit has no {bad}; use bev and/or 3d")
    for needed in ("label_2", "results/data", "split.txt"):
        if not (a.data / needed).exists():
            p.error(f"--data: {a.data / needed} does not exist")
    try:
        dev: DevkitRun = run_devkit(a.devkit, a.data, a.keep)
        ours = run_ours(a.data, metrics)
    except (RuntimeError, FileNotFoundError, ValueError) as e:
        print(f"compare_devkit: error: {e}", file=sys.stderr)
        return 1
    cmp = compare(ours.ap, dev.ap, metrics)
    print(f"data: {a.data} ({dev.n_frames} frames)")
    print(f"devkit: {dev.proc.seconds:.2f} s (2D, AOS, BEV, 3D), ours: {ours.proc.seconds:.2f} s ({','.join(metrics)})")
    for note in dev.notes:
        print(f"note: {note}")
    print(format_table(cmp))
    worst = cmp.worst()
    if worst is not None:
        key, o, d = worst
        print(f"max |ours - devkit| = {cmp.max_abs_diff:.6f} "
              f"({key.cls} {key.metric} {key.difficulty} {key.recall}: ours {o:.6f}, devkit {d:.6f})")
    if cmp.one_sided:
        print("figures on one side only: " + ", ".join(f"{k.cls}/{k.metric}/{k.recall}/{k.difficulty}"
                                                      for k in cmp.one_sided))
    ok = not cmp.one_sided and cmp.max_abs_diff <= a.tol
    print("AGREE" if ok else f"DISAGREE (tolerance {a.tol})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
