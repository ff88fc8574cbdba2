"""Time the regeneration of a study's tests from published checkpoints: this tree against a baseline.

Each side runs ``cornerpoint3d study run SPEC --out OUT --no-train --jobs N`` into a fresh
study folder (every run's checkpoint under ``checkpoints/``: nothing trains, every test runs),
from the repository root, with ``PYTHONPATH`` at this tree's ``src`` or, with ``--baseline REV``,
at the ``src`` of REV checked out in a temporary worktree. The two sides alternate ``--repeats``
times, so both see the same load; the figures are each side's wall time, its seconds per test,
the ratio, and whether the two sides wrote the same predictions, ground truth and metrics
(byte for byte). ``--extrapolate N`` also prints each side's time for N tests at its measured
seconds per test (docs/performance.md: how the paper study's tests are counted). The baseline
reads a copy of the spec without the run keys only ``study publish`` reads (``release``), which
a revision from before them refuses as unknown.

    .venv/bin/python benchmarks/study_regen_speed.py --baseline 7e14616 --jobs 2 --extrapolate 97 \\
        --root sim-kitti=data/sim/kitti --root sim-nuscenes=data/sim/nuscenes

The whole regeneration of a report from published checkpoints, as on a fresh clone: with
``--fresh-domains`` every simulated domain of the spec not given by ``--root`` is generated
into the side's temporary folder (its time is part of ``study run``'s), and with ``--report``
each side then also runs ``cornerpoint3d study report OUT --out OUT/report`` (with
``--jobs N`` where that side's command has it); the table gives each part and the sum.

    .venv/bin/python benchmarks/study_regen_speed.py --spec configs/studies/paper.yaml --baseline 8d1ef43 \\
        --jobs 2 --fresh-domains --report
"""

from __future__ import annotations

import argparse
import filecmp
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import List, Optional, Sequence

from baseline_tree import worktree

ROOT = Path(__file__).resolve().parents[1]
SPEC = Path(__file__).resolve().parent / "study_regen_small.yaml"


def _timed(src: Path, args: List[str]) -> float:
    """Seconds of ``cornerpoint3d ARGS`` with the package of ``src`` (from the repository root)."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "cornerpoint3d", *args], cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=str(src)), stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)
    seconds = time.monotonic() - start
    if done.returncode != 0:
        sys.exit(f"{' '.join(args[:2])} with {src} failed:\n{done.stdout[-3000:]}")
    return seconds


def regenerate(src: Path, spec: Path, out: Path, jobs: int, roots: Sequence[str]) -> float:
    """Seconds of ``study run SPEC --out OUT --no-train --jobs N`` with the package of ``src``."""
    args = ["study", "run", str(spec), "--out", str(out), "--no-train", "--jobs", str(jobs)]
    for root in roots:
        args += ["--root", root]
    return _timed(src, args)


def report(src: Path, out: Path, jobs: int, roots: Sequence[str]) -> float:
    """Seconds of ``study report OUT --out OUT/report`` with the package of ``src`` (``--jobs N``
    where its command has the flag)."""
    args = ["study", "report", str(out), "--out", str(out / "report")]
    helped = subprocess.run([sys.executable, "-m", "cornerpoint3d", "study", "report", "--help"], cwd=ROOT,
                            env=dict(os.environ, PYTHONPATH=str(src)), stdout=subprocess.PIPE, text=True).stdout
    if "--jobs" in helped:
        args += ["--jobs", str(jobs)]
    for root in roots:
        args += ["--root", root]
    return _timed(src, args)


#: run keys only ``study publish`` reads (what a baseline from before them does not know)
PUBLISH_ONLY_RUN_KEYS = ("release",)


def baseline_spec(spec: Path, folder: Path) -> Path:
    """``spec``, or where a run has :data:`PUBLISH_ONLY_RUN_KEYS`, a copy in ``folder`` without
    them: they change neither a run nor a test, and an older ``study`` refuses them as unknown."""
    import yaml

    data = yaml.safe_load(spec.read_text())
    runs = data.get("runs") or {}
    if not any(isinstance(r, dict) and set(PUBLISH_ONLY_RUN_KEYS) & set(r) for r in runs.values()):
        return spec.resolve()
    data["runs"] = {n: {k: v for k, v in r.items() if k not in PUBLISH_ONLY_RUN_KEYS} for n, r in runs.items()}
    copy = folder / spec.name
    copy.write_text(yaml.safe_dump(data, sort_keys=False))
    return copy


def fresh_roots(spec: Path, given: Sequence[str], folder: Path) -> List[str]:
    """``NAME=PATH`` for every simulated domain of ``spec`` not in ``given``: a folder under ``folder``."""
    import yaml

    named = {g.split("=", 1)[0] for g in given}
    domains = yaml.safe_load(spec.read_text()).get("domains", {})
    return [f"{name}={folder / name}" for name, d in domains.items() if name not in named and "preset" in d]


def outputs(out: Path) -> List[Path]:
    """The files every test wrote (predictions, ground truth, metrics.json, summary.json), relative to
    ``out``: ``tests/<test>/...``, not the test folders' lock files beside them (a process id each)."""
    return sorted(p.relative_to(out) for p in (out / "tests").rglob("*")
                  if p.is_file() and len(p.relative_to(out).parts) > 2)


def differing_outputs(a: Path, b: Path, own_domains: bool = False) -> List[str]:
    """The test files that are not byte-identical in study folders ``a`` and ``b`` (or in one only);
    ``own_domains``: each side read domains of its own folder, so a ``summary.json`` is compared
    without the ``data`` path it records."""
    import json

    def same(f: Path) -> bool:
        if own_domains and f.name == "summary.json":
            return ({k: v for k, v in json.loads((a / f).read_text()).items() if k != "data"}
                    == {k: v for k, v in json.loads((b / f).read_text()).items() if k != "data"})
        return filecmp.cmp(a / f, b / f, shallow=False)

    files_a, files_b = set(outputs(a)), set(outputs(b))
    return sorted([str(f) for f in files_a ^ files_b] + [str(f) for f in files_a & files_b if not same(f)])


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--spec", type=Path, default=SPEC, help=f"study spec (default {SPEC.relative_to(ROOT)})")
    parser.add_argument("--baseline", default=None, metavar="REV", help="git revision timed beside this tree")
    parser.add_argument("--jobs", type=int, default=2, help="study run --jobs (default 2)")
    parser.add_argument("--repeats", type=int, default=1, help="times each side runs (alternating)")
    parser.add_argument("--root", action="append", default=[], metavar="NAME=PATH", help="study run --root")
    parser.add_argument("--extrapolate", type=int, default=None, metavar="TESTS",
                        help="also print each side's time for this many tests")
    parser.add_argument("--fresh-domains", action="store_true",
                        help="generate the spec's simulated domains (those without --root) into each side's folder")
    parser.add_argument("--report", action="store_true", help="also time each side's `study report`")
    args = parser.parse_args(argv)
    with worktree(args.baseline, "study_regen_") as base, tempfile.TemporaryDirectory(prefix="study_regen_") as tmp:
        sides = [("new", ROOT / "src")] + ([(f"old {args.baseline}", base / "src")] if base is not None else [])
        times = {name: [] for name, _ in sides}
        reports = {name: [] for name, _ in sides}
        for k in range(args.repeats):
            for name, src in sides:
                out = Path(tmp) / f"{name.split()[0]}-{k}"
                roots = list(args.root) + (fresh_roots(args.spec, args.root, Path(tmp) / f"domains-{out.name}")
                                           if args.fresh_domains else [])
                spec = args.spec.resolve() if name == "new" else baseline_spec(args.spec, Path(tmp))
                times[name].append(regenerate(src, spec, out, args.jobs, roots))
                line = f"{name}: study run {times[name][-1]:.1f} s"
                if args.report:
                    reports[name].append(report(src, out, args.jobs, roots))
                    line += f", study report {reports[name][-1]:.1f} s"
                print(line, flush=True)
        tests = len({p.parts[1] for p in outputs(Path(tmp) / "new-0")})  # tests/<test folder>/...
        print(f"\n{args.spec.name}: {tests} tests, --jobs {args.jobs}, {os.cpu_count()} cores, "
              f"load average {os.getloadavg()[0]:.1f}" + (", domains generated" if args.fresh_domains else ""))
        print(f"{'side':<16}{'run s':>10}{'s/test':>10}" + (f"{'report s':>10}{'total min':>11}" if args.report else "")
              + (f"{f'{args.extrapolate} tests, min':>18}" if args.extrapolate else ""))
        for name, _ in sides:
            wall = min(times[name])
            row = f"{name:<16}{wall:>10.1f}{wall / tests:>10.1f}"
            if args.report:
                row += f"{min(reports[name]):>10.1f}{(wall + min(reports[name])) / 60:>11.1f}"
            if args.extrapolate:
                row += f"{wall / tests * args.extrapolate / 60:>18.1f}"
            print(row)
        if base is not None:
            old, new = min(times[sides[1][0]]), min(times["new"])
            differ = differing_outputs(Path(tmp) / "new-0", Path(tmp) / "old-0", args.fresh_domains)
            print(f"speed-up {old / new:.2f}x; outputs byte-identical: {not differ}")
            for name in differ[:20]:
                print(f"  differs: {name}")
            return 1 if differ else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
