"""``cornerpoint3d bench``: run the speed benchmarks in ``benchmarks/`` and print their figures.

The benchmark scripts live in the repository's ``benchmarks/`` folder (they
are not part of the installed package); this command finds them next to the
source tree and runs the chosen one with the current interpreter.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from cornerpoint3d.errors import InputError

BENCHMARKS = {
    "eval": "eval_speed.py",
    "sim": "sim_speed.py",
    "infer": "infer_speed.py",
}


def _benchmarks_dir() -> Path:
    return Path(__file__).resolve().parents[3] / "benchmarks"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("which", choices=sorted(BENCHMARKS), help="which benchmark to run")
    parser.add_argument("extra", nargs=argparse.REMAINDER, help="arguments passed to the benchmark script")


def run(args: argparse.Namespace) -> int:
    script = _benchmarks_dir() / BENCHMARKS[args.which]
    if not script.is_file():
        raise InputError("benchmark script not found (run from a source checkout)", script)
    # argument list, no shell: user input is never interpreted by a shell
    return subprocess.call([sys.executable, str(script), *args.extra])
