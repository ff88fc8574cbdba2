"""A study's tests grouped so that one worker process runs many of them (``study run --jobs N``).

A test's process start (imports, the numba kernels of the NMS and the evaluator compiled on
first use) and its target's preparation (reading, integration, voxelization, ground truth)
do not depend on the model; run one test per process and the study pays them for every test.
So the tests that wait for no training are ordered by target, then by config file and test
settings (the keys the prepared frames depend on, :mod:`cornerpoint3d.engine.target_inputs`),
and cut into one contiguous share per job slot: each worker reads a target at most once per
share and compiles once (docs/studies.md, docs/performance.md: the figures).

A worker writes each test's outputs and log exactly as a test of its own would, skips a test
finished meanwhile (its ``metrics.json`` there), and goes on after a failed test; a study run
again resumes with the tests left unfinished.
"""

from __future__ import annotations

import os
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Hashable, List, Sequence, Tuple, TypeVar

from cornerpoint3d.errors import InputError

T = TypeVar("T")


@dataclass(frozen=True)
class WorkerTests:
    """The tests one worker runs, in order: ``(label, TestRequest, log file)`` each."""

    tests: Tuple[Tuple[str, Any, Path], ...]


def shares(items: Sequence[T], key: Callable[[T], Hashable], slots: int) -> List[List[T]]:
    """``items`` sorted by ``key`` (stable: equal keys keep their order) and cut into at most
    ``slots`` contiguous shares of sizes differing by at most one (no empty share)."""
    if slots < 1:
        raise InputError(f"--jobs must be at least 1, not {slots}")
    ordered = sorted(items, key=lambda i: str(key(i)))
    count = min(slots, len(ordered))
    out, start = [], 0
    for k in range(count):
        size = len(ordered) // count + (1 if k < len(ordered) % count else 0)
        out.append(ordered[start:start + size])
        start += size
    return out


def run_share(share: WorkerTests) -> int:
    """A worker's body (module level: it runs in a spawned process): every test of ``share``
    not finished yet, in order, each with its output in its own log; 0 when all succeeded."""
    from cornerpoint3d.engine.api import test
    from cornerpoint3d.engine.target_inputs import TargetInputs

    inputs, failed = TargetInputs(), []
    for label, request, log in share.tests:
        if (Path(request.out) / "metrics.json").is_file():
            print(f"study: {label} finished before, skipped", flush=True)
            continue
        print(f"study: {label} -> {request.out} (log {log})", flush=True)
        with _output_to(Path(log)):
            try:
                test(request, echo=False, inputs=inputs)
            except InputError as e:
                print(f"error: {e}", file=sys.stderr)
                failed.append(label)
            except Exception:  # noqa: B902 - one test's failure goes to its log, the share goes on
                traceback.print_exc()
                failed.append(label)
    print(f"study: {len(share.tests) - len(failed)} of {len(share.tests)} tests done; "
          f"prepared frames reused {inputs.reused} times", flush=True)
    for label in failed:
        print(f"study: FAILED {label}", flush=True)
    return 1 if failed else 0


class _output_to:
    """stdout and stderr (at the descriptor level) appended to ``log`` while inside, then restored."""

    def __init__(self, log: Path):
        self.log = log

    def __enter__(self) -> None:
        self.log.parent.mkdir(parents=True, exist_ok=True)
        sys.stdout.flush()
        sys.stderr.flush()
        self.saved = (os.dup(1), os.dup(2))
        fd = os.open(self.log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)

    def __exit__(self, *exc: Any) -> None:
        sys.stdout.flush()
        sys.stderr.flush()
        for fd, saved in zip((1, 2), self.saved):
            os.dup2(saved, fd)
            os.close(saved)
