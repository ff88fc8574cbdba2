"""Speed of a study report: wall and CPU seconds of ``build_report`` over a study folder.

The report's cost is its bootstrap intervals (every row's AP and every compared pair's paired
difference, ``spec.bootstrap`` replicates each) and its pictures; this times the computation
(``figures`` off; ``--figures``: on, the tables' precision-recall and G_cs pictures drawn into a
temporary folder) of the tables matching ``--tables`` (default all) of the study folder's spec,
cut down to those tables (sweeps, heatmaps and G_cs panels left out), as a study still under
way is reported (``partial``: the rows that are tested). With ``--baseline REV`` the same of
git revision REV (a temporary worktree, ``PYTHONPATH`` at its ``src``) is timed too, the two
alternating over ``--rounds``, and the ratio of the medians printed, and whether the two reports
are the same (a digest of each). ``--jobs N``: this checkout's report computes its intervals in N
processes (CPU seconds then count theirs too). Paths are read as ``study report`` reads them: the
study folder, the spec and the spec's own relative paths from the current directory, so that a
study run in another checkout is timed from there (``python /path/to/benchmarks/report_speed.py
runs/study_paper`` in that checkout).

    .venv/bin/python benchmarks/report_speed.py runs/study_paper --tables 'main_w2k_*' --baseline HEAD --jobs 2
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import List, Optional, Tuple

import yaml

from baseline_tree import worktree

ROOT = Path(__file__).resolve().parents[1]

#: run in a child with the package of one tree on PYTHONPATH: prints wall and CPU seconds (its own
#: and its forked processes') and a digest of the report (the same numbers give the same digest)
_TIME_REPORT = (
    "import hashlib, json, sys, time, resource; from pathlib import Path; "
    "from cornerpoint3d.study.spec import load_study; from cornerpoint3d.study.report import build_report; "
    "spec = load_study(sys.argv[1]); jobs = json.loads(sys.argv[3]); t = time.perf_counter(); "
    "figures = Path(sys.argv[4]) if sys.argv[4] else None; "
    "report = build_report(spec, Path(sys.argv[2]), figures, partial=True, **jobs); "
    "cpu = sum(resource.getrusage(w).ru_utime for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)); "
    "print(json.dumps({'wall': time.perf_counter() - t, 'cpu': cpu, 'claims': report['claims'], "
    "'digest': hashlib.sha256(json.dumps(report, sort_keys=True, default=str).encode()).hexdigest()[:12]}))")


def cut_spec(spec_file: Path, patterns: List[str], dst: Path) -> Tuple[Path, List[str]]:
    """``spec_file`` with only the tables matching ``patterns``, written to ``dst``; their names."""
    spec = yaml.safe_load(spec_file.read_text())
    tables = [t for t in spec.get("tables", []) if any(fnmatch.fnmatchcase(t["name"], p) for p in patterns)]
    if not tables:
        raise SystemExit(f"no table of {spec_file} matches {patterns}")
    spec["tables"] = tables
    for key in ("sweeps", "heatmaps", "gcs_panels"):
        spec.pop(key, None)
    dst.write_text(yaml.safe_dump(spec, sort_keys=False))
    return dst, [t["name"] for t in tables]


def time_report(src: Path, spec: Path, study: Path, jobs: Optional[int] = None,
                figures: Optional[Path] = None) -> dict:
    """One report's timings with the package of ``src`` (``jobs``: ``build_report``'s, where it has
    them; ``figures``: where it draws its pictures, none if not given), run in the current
    directory, against which the spec's relative paths are read."""
    options = json.dumps({} if jobs is None else {"jobs": jobs})
    args = [str(spec), str(study), options, "" if figures is None else str(figures)]
    out = subprocess.run([sys.executable, "-c", _TIME_REPORT, *args], check=True,
                         env=dict(os.environ, PYTHONPATH=str(src)), stdout=subprocess.PIPE, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("study", type=Path, help="a study folder (`cornerpoint3d study run`)")
    p.add_argument("--spec", type=Path, default=None, help="its spec (default: the one the study ran)")
    p.add_argument("--tables", nargs="+", default=["*"], metavar="PATTERN", help="tables to report (shell patterns)")
    p.add_argument("--rounds", type=int, default=1, help="timings of each tree, alternating")
    p.add_argument("--baseline", default=None, metavar="REV", help="also time git revision REV, side by side")
    p.add_argument("--jobs", type=int, default=None,
                   help="this checkout's processes for the intervals (default: build_report's, 1)")
    p.add_argument("--figures", action="store_true",
                   help="also draw the tables' pictures (into a temporary folder, a new one each time)")
    p.add_argument("--baseline-jobs", type=int, default=None,
                   help="the baseline's (only for a revision whose build_report takes jobs)")
    a = p.parse_args(argv)
    spec_file = a.spec or Path(json.loads((a.study / "study.json").read_text())["spec"])
    with tempfile.TemporaryDirectory() as tmp, worktree(a.baseline, "report_speed_base_") as base:
        spec, names = cut_spec(spec_file.resolve(), a.tables, Path(tmp) / "spec.yaml")
        print(f"report of {len(names)} tables of {spec_file}: {', '.join(names)}")
        now: List[dict] = []
        old: List[dict] = []
        def figures(side: str, i: int) -> Optional[Path]:
            if not a.figures:
                return None
            folder = Path(tmp) / f"figures_{side}_{i}"
            folder.mkdir()
            return folder

        for i in range(a.rounds):
            now.append(time_report(ROOT / "src", spec, a.study, a.jobs, figures("now", i)))
            if base is not None:
                old.append(time_report(base / "src", spec, a.study, a.baseline_jobs, figures("base", i)))
        line = (f"this checkout: {statistics.median(t['wall'] for t in now):.1f} s wall, "
                f"{statistics.median(t['cpu'] for t in now):.1f} s CPU (median of {a.rounds}); "
                f"claims {now[0]['claims']}, report {now[0]['digest']}")
        if base is not None:
            ratio = statistics.median(t["wall"] for t in old) / statistics.median(t["wall"] for t in now)
            line += (f"\n{a.baseline}: {statistics.median(t['wall'] for t in old):.1f} s wall, "
                     f"{statistics.median(t['cpu'] for t in old):.1f} s CPU; claims {old[0]['claims']}, "
                     f"report {old[0]['digest']}; speed-up {ratio:.2f}x; the same report: "
                     f"{old[0]['digest'] == now[0]['digest']}")
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
