"""Run a study's independent steps side by side on one machine (``study run --jobs N``).

On a CPU two trainings of one process each finish sooner than the same two trained one after
the other with two processes each: a run whose processes split one batch waits at every shared
BatchNorm layer for the slower half, and the DDP gradient sum is one more meeting point; two
separate runs never wait for each other (README "Studies": 1.23x-1.33x more iterations per
hour on a 2-core machine, ``benchmarks/study_jobs_speed.py``).

A job is a module-level function and its (picklable) argument, run in a spawned process whose
output goes to the job's log file; a job starts once the jobs it needs ended with 0 and is
skipped when one of them failed. Each job runs in its own process group, which ends with the
study however the study ends (Ctrl-C, SIGTERM, even SIGKILL: the kernel then sends the job a
SIGTERM), data workers and training ranks included; every job resumes (training from its last
checkpoint) when the study is run again.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from cornerpoint3d.errors import InputError

SKIPPED = -1  # the status of a job whose prerequisite failed


@dataclass(frozen=True)
class Job:
    """One step of a study.

    Attributes:
        name: unique among the jobs; what other jobs' ``needs`` name.
        target: module-level function, ``target(payload)`` returns 0 on success.
        payload: its argument (picklable: the job runs in a spawned process).
        log: file the job's stdout and stderr are appended to.
        needs: names of the jobs that must end with 0 first.
        threads: torch CPU threads in the job's process (``None``: torch's choice).
    """

    name: str
    target: Callable[[Any], int]
    payload: Any
    log: Path
    needs: Tuple[str, ...] = ()
    threads: Optional[int] = None


def _job_entry(target: Callable[[Any], int], payload: Any, log: str, threads: Optional[int], parent: int) -> None:
    """Body of a job's process: output to ``log``, then ``target(payload)``; exit with its status."""
    from cornerpoint3d.process_lifetime import die_with_parent

    # The job and the processes it starts (data workers, training ranks) form one group, and a
    # SIGTERM, which the kernel also sends when the study dies however it dies, ends all of it.
    os.setpgid(0, 0)
    signal.signal(signal.SIGTERM, _end_group)
    die_with_parent(parent, signal.SIGTERM)
    Path(log).parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(fd, 1)  # at the descriptor level: the C++ code's and child processes' output too
    os.dup2(fd, 2)
    os.close(fd)
    use_threads(threads)
    status = 1
    try:
        status = int(target(payload) or 0)
    except InputError as e:
        print(f"error: {e}", file=sys.stderr)
    except BaseException:  # noqa: B902 - the job's whole failure goes to its log, the study goes on
        traceback.print_exc()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)  # no interpreter teardown (see engine.local_launch: Gloo's threads at exit)


def use_threads(threads: Optional[int]) -> None:
    """A job's torch CPU threads, for torch and for the processes it starts (``None``: torch's choice)."""
    if threads is not None:
        os.environ["OMP_NUM_THREADS"] = str(threads)
        import torch

        torch.set_num_threads(threads)


def _ready(job: Job, status: Dict[str, int]) -> Optional[bool]:
    """True: every job it needs succeeded; False: one failed or was skipped; None: not yet known."""
    if any(status.get(n, 0) != 0 for n in job.needs if n in status):
        return False
    return True if all(n in status for n in job.needs) else None


def run_jobs(jobs: Sequence[Job], slots: int, log: Callable[[str], None] = print) -> Dict[str, int]:
    """Run ``jobs``, at most ``slots`` at a time, each once the jobs it needs succeeded; the
    earliest ready job in ``jobs``' order starts first. Returns each job's exit status
    (:data:`SKIPPED` where a prerequisite failed). Needs that name no job here count as met."""
    if slots < 1:
        raise InputError(f"--jobs must be at least 1, not {slots}")
    names = {j.name for j in jobs}
    if len(names) != len(jobs):
        raise InputError("two jobs of a study have the same name")
    jobs = [Job(j.name, j.target, j.payload, j.log, tuple(n for n in j.needs if n in names), j.threads)
            for j in jobs]
    ctx = multiprocessing.get_context("spawn")  # never fork a process that ran torch threads
    status: Dict[str, int] = {}
    pending: List[Job] = list(jobs)
    running: Dict[int, Tuple[Job, Any, float]] = {}
    # a SIGTERM (a scheduler's or `kill`'s) unwinds through ``finally`` so the jobs stop with us
    previous = signal.signal(signal.SIGTERM, _interrupted) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        while pending or running:
            for job in list(pending):
                ready = _ready(job, status)
                if ready is False:
                    pending.remove(job)
                    status[job.name] = SKIPPED
                    log(f"study: skip {job.name} (a step it needs failed)")
                elif ready and len(running) < slots:
                    pending.remove(job)
                    proc = ctx.Process(target=_job_entry, daemon=False,
                                       args=(job.target, job.payload, str(job.log), job.threads, os.getpid()))
                    proc.start()
                    running[proc.sentinel] = (job, proc, time.monotonic())
                    log(f"study: start {job.name} (log {job.log})")
            if not running:
                if pending:  # nothing runs and nothing can start: only a cycle does that
                    raise InputError(f"study steps wait on each other: {[j.name for j in pending]}")
                break
            for sentinel in multiprocessing.connection.wait(list(running)):
                job, proc, started = running.pop(sentinel)
                proc.join()
                code = proc.exitcode if proc.exitcode is not None and proc.exitcode >= 0 else 128 - (proc.exitcode or 0)
                status[job.name] = code
                minutes = (time.monotonic() - started) / 60
                outcome = "done" if code == 0 else f"FAILED (status {code}, see {job.log})"
                log(f"study: {outcome}: {job.name} in {minutes:.1f} min")
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        _stop([proc for _, proc, _ in running.values()])
    return status


def _end_group(signum, frame) -> None:
    os.killpg(0, signal.SIGKILL)  # this process too: checkpoints and test outputs are written whole


def _interrupted(signum, frame) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _stop(procs: Sequence[Any]) -> None:
    """End running jobs with the processes they started: SIGTERM to each job's process group,
    SIGKILL to what is left after 10 s (a data worker killed in the middle of handing over a
    batch can otherwise wait for its reader forever)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for proc in procs:
            for kill, target in ((os.killpg, proc.pid), (os.kill, proc.pid)):  # the job itself too,
                try:  # should it not have made its group yet
                    kill(target, sig)
                except (ProcessLookupError, PermissionError):
                    pass
        deadline = time.monotonic() + 10
        for proc in procs:
            proc.join(max(0.0, deadline - time.monotonic()))
        if sig == signal.SIGTERM:
            time.sleep(0.5)  # the group's other members (data workers) get their moment too
