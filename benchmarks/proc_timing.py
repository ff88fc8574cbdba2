"""Run a child process and measure its wall time and peak resident memory."""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from dataclasses import dataclass
from typing import Dict, List, Optional


@dataclass
class ProcResult:
    """One finished child process.

    Attributes:
        returncode: its exit status.
        seconds: wall-clock seconds from start to exit.
        maxrss_mib: its peak resident set size (``ru_maxrss`` of that child alone), MiB.
        stdout / stderr: what it printed.
    """

    returncode: int
    seconds: float
    maxrss_mib: float
    stdout: str
    stderr: str


def run_measured(cmd: List[str], env: Optional[Dict[str, str]] = None, cwd: Optional[str] = None) -> ProcResult:
    """Run ``cmd`` (a list, no shell) and wait for it with ``os.wait4`` to get its own rusage."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env, cwd=cwd)
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return ProcResult(proc.returncode, seconds, usage.ru_maxrss / 1024.0,  # Linux: KiB
                          out.read().decode("utf-8", "replace"), err.read().decode("utf-8", "replace"))
