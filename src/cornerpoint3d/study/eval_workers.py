"""A study's tests grouped so that one worker process runs many of them (``study run --jobs N``).

A test's process start (imports, the numba kernels of the NMS and the evaluator compiled on
first use) and its target's preparation (reading, integration, voxelization, ground truth)
do not depend on the model; run one test per process and the study pays them for every test.
So the tests that wait for no training are ordered by target, then by family (a first stage's
run and the runs built on it), config file and test settings (the keys the prepared frames
depend on, :mod:`cornerpoint3d.engine.target_inputs`), and cut into one contiguous share per
job slot, never inside a family: each worker reads a target at most once per share and
compiles once. A family's tests are loaded together, and those whose models share a first
stage (an EdgeHead and the one-stage detector it was built on) run through it once
(:mod:`cornerpoint3d.engine.first_stage_sharing`): the first stage is most of an EdgeHead's test time
(docs/studies.md, docs/performance.md: the figures).

The shares are where the workers start, not walls between them: every worker of a run holds the
whole ordered list and a claims folder of the run, starts at the first test of its share and
takes the blocks (a family's tests on one target) in order from there, wrapping around, each
block it is the first to claim (an exclusively created file per block). A worker whose share
took less time than the weights said then goes on with the blocks another has not reached, so
the run ends when the work does, not when the slowest share does, and each worker still reads
a target's frames in long runs of that target.

A worker writes each test's outputs and log exactly as a test of its own would, skips a test
finished meanwhile (its ``metrics.json`` there), and goes on after a failed test; a study run
again resumes with the tests left unfinished.
"""

from __future__ import annotations

import os
import shutil
import sys
import traceback
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Hashable, List, Optional, Sequence, Tuple, TypeVar

from cornerpoint3d.errors import InputError

T = TypeVar("T")


@dataclass(frozen=True)
class WorkerTests:
    """The tests one worker runs, in order: ``(label, TestRequest, log file)`` each.

    ``families``: one label per test (or none). The consecutive tests of one family (a first
    stage's run and the runs built on it, on one target) are loaded together, and those whose
    models share a first stage run through it once (:mod:`cornerpoint3d.engine.first_stage_sharing`)."""

    tests: Tuple[Tuple[str, Any, Path], ...]
    families: Tuple[Hashable, ...] = ()
    #: the folder the workers of one run claim blocks in (module doc); None: every test is this worker's
    claims: Optional[str] = None
    #: the test it starts at (its share's first; a block's first), then on in order, wrapping
    start: int = 0


#: the claims folders of the runs of a study, inside its logs folder (removed when the run ends)
CLAIMS_PREFIX = "test-claims-"


def claiming_workers(groups: Sequence[Sequence[Tuple[str, Any, Path]]], families: Sequence[Sequence[Hashable]],
                     logs: Path) -> List[WorkerTests]:
    """One :class:`WorkerTests` per share of ``groups`` (the output of :func:`shares`, as tests with
    their family labels): each holds every test, starts at its share's first and claims blocks in
    a claims folder of this run under ``logs`` (module doc); a single share claims nothing."""
    tests = tuple(t for g in groups for t in g)
    labels = tuple(f for fs in families for f in fs)
    claims = str(Path(logs) / f"{CLAIMS_PREFIX}{uuid.uuid4().hex[:12]}") if len(groups) > 1 else None
    starts = [sum(len(g) for g in groups[:k]) for k in range(len(groups))]
    return [WorkerTests(tests, labels, claims, start) for start in starts]


def remove_claims(logs: Path) -> None:
    """Remove the claims folders of finished or interrupted runs under ``logs`` (the study
    folder's lock holder only: a running worker's folder must stay)."""
    for folder in Path(logs).glob(f"{CLAIMS_PREFIX}*"):
        shutil.rmtree(folder, ignore_errors=True)


def _claim(claims: Path, block: int) -> bool:
    """Whether this worker is the first to claim ``block`` (creates its file exclusively)."""
    claims.mkdir(parents=True, exist_ok=True)
    try:
        os.close(os.open(claims / str(block), os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644))
    except FileExistsError:
        return False
    return True


def shares(items: Sequence[T], key: Callable[[T], Hashable], slots: int,
           family: Optional[Callable[[T], Hashable]] = None,
           weight: Optional[Callable[[T], float]] = None) -> List[List[T]]:
    """``items`` sorted by ``key`` (stable: equal keys keep their order) and cut into at most
    ``slots`` contiguous shares (no empty one) of about equal ``weight`` (default 1 an item: sizes
    differing by at most one), never between two items of one ``family`` (given: consecutive once
    sorted, e.g. a prefix of the key)."""
    if slots < 1:
        raise InputError(f"--jobs must be at least 1, not {slots}")
    ordered = sorted(items, key=lambda i: str(key(i)))
    blocks: List[List[T]] = []
    for item in ordered:
        if blocks and family is not None and family(item) == family(blocks[-1][-1]):
            blocks[-1].append(item)
        else:
            blocks.append([item])
    weights = [sum(weight(i) if weight else 1.0 for i in block) for block in blocks]
    count = min(slots, len(blocks))
    total, out, current, done = sum(weights), [], [], 0.0
    for block, w in zip(blocks, weights):
        # cut before the block once the shares so far hold their part of the total
        if current and len(out) < count - 1 and done >= total * (len(out) + 1) / count - 1e-9:
            out.append(current)
            current = []
        current.extend(block)
        done += w
    if current:
        out.append(current)
    return out


def run_share(share: WorkerTests) -> int:
    """A worker's body (module level: it runs in a spawned process): every test of ``share``
    not finished yet, in order, each with its output in its own log; 0 when all succeeded."""
    from cornerpoint3d.engine.target_inputs import TargetInputs

    inputs, failed, ran = TargetInputs(), [], 0
    families = share.families or tuple(range(len(share.tests)))
    blocks, start = [], 0
    while start < len(share.tests):
        end = start + 1
        while end < len(share.tests) and families[end] == families[start]:
            end += 1
        blocks.append((start, end))
        start = end
    first = next((k for k, (b, _) in enumerate(blocks) if b >= share.start), 0)
    for start, end in blocks[first:] + blocks[:first]:
        if share.claims is not None and not _claim(Path(share.claims), start):
            continue  # another worker has it
        todo = []
        for label, request, log in share.tests[start:end]:
            if (Path(request.out) / "metrics.json").is_file():
                print(f"study: {label} finished before, skipped", flush=True)
            else:
                todo.append((label, request, Path(log)))
        failed += _run_family(todo, inputs)
        ran += end - start
    claimed = f" (this worker's claims of the run's {len(share.tests)})" if share.claims is not None else ""
    print(f"study: {ran - len(failed)} of {ran} tests done{claimed}; prepared frames reused {inputs.reused} times",
          flush=True)
    for label in failed:
        print(f"study: FAILED {label}", flush=True)
    return 1 if failed else 0


def _run_family(tests: Sequence[Tuple[str, Any, Path]], inputs: Any) -> List[str]:
    """Resolve ``tests`` (each its output in its log), run them in groups that share a first
    stage (a group's output in each of its logs); the labels of the tests that failed."""
    from cornerpoint3d.engine.api import resolve_test
    from cornerpoint3d.engine.first_stage_sharing import sharing_groups

    failed, resolved = [], []
    for label, request, log in tests:
        print(f"study: {label} -> {request.out} (log {log})", flush=True)
        with _output_to(log):
            run = _guarded(lambda: resolve_test(request))
        if run is None:
            failed.append(label)
        else:
            resolved.append((label, log, run))
    if not resolved:
        return failed
    try:
        groups = sharing_groups([run for _, _, run in resolved])
    except Exception:  # noqa: B902 - a target that cannot be read: each test then reports it in its own log
        groups = [[k] for k in range(len(resolved))]
    for group in groups:
        members = [resolved[k] for k in group]
        if len(members) > 1:
            print(f"study: {', '.join(label for label, _, _ in members)}: one pass through their first stage",
                  flush=True)
        if not _run_group(members, inputs):
            failed += [label for label, _, _ in members]
    return failed


def _run_group(members: Sequence[Tuple[str, Path, Any]], inputs: Any) -> bool:
    """:func:`~cornerpoint3d.engine.api.test_resolved` of the members' runs, its output written to
    the first member's log and copied to the others'; whether it succeeded."""
    from cornerpoint3d.engine.api import test_resolved

    first = members[0][1]
    if len(members) > 1:
        for _, log, _ in members:
            _append(log, f"tested in one pass through their shared first stage: {', '.join(m[0] for m in members)}\n"
                    .encode())
    before = first.stat().st_size if first.is_file() else 0
    with _output_to(first):
        ok = _guarded(lambda: test_resolved([run for _, _, run in members], echo=False, inputs=inputs)) is not None
    with open(first, "rb") as f:
        f.seek(before)
        written = f.read()
    for _, log, _ in members[1:]:
        _append(log, written)
    return ok


def _append(log: Path, data: bytes) -> None:
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "ab") as f:
        f.write(data)


def _guarded(call: Callable[[], T]) -> Optional[T]:
    """``call()``, or ``None`` after printing its error: one line for an :class:`InputError`, else the traceback."""
    try:
        return call()
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
    except Exception:  # noqa: B902 - one test's failure goes to its log, the share goes on
        traceback.print_exc()
    return None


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
