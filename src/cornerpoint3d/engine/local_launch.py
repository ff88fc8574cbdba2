"""Several single-thread training processes on one CPU, started by ``cornerpoint3d train`` itself.

One process with two torch threads trains hardly faster than with one (the sparse
convolutions are many small, memory-bound operations, and spconv's CPU scatter must run
single-threaded); two processes of one thread each, every one computing half of the
batch, keep both cores busy. :func:`launch` starts them as a ``torchrun`` would (``RANK``,
``WORLD_SIZE``, ``MASTER_ADDR``/``MASTER_PORT``, Gloo) with
``CORNERPOINT3D_SHARED_BATCH=1``, so that they split the recipe's batch instead of each
taking a full one (see :mod:`cornerpoint3d.models.shared_batch`); the batch statistics are
summed through shared memory (:mod:`cornerpoint3d.engine.shm_sum`), the gradients by DDP. The processes die with
their parent, and their data-loader workers with them (:mod:`cornerpoint3d.process_lifetime`: a
SIGKILL of ``cornerpoint3d train`` ends the whole run, which the same command then resumes),
and when one fails the others are stopped.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import signal
import socket
import sys
from typing import Any, Callable, List

from cornerpoint3d.engine import shm_sum
from cornerpoint3d.engine.distributed import SHARED_BATCH_ENV
from cornerpoint3d.process_lifetime import die_with_parent


def usable_cpus() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def processes_for_batch(batch_size: int, cpus: int) -> int:
    """The most processes, at most ``cpus``, that split a batch of ``batch_size`` frames evenly."""
    return max(n for n in range(1, max(1, min(batch_size, cpus)) + 1) if batch_size % n == 0)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _entry(rank: int, world_size: int, port: int, parent: int, shared_file: str,
           target: Callable[[Any], int], payload: Any) -> None:
    """Body of launched process ``rank``: join the job as a torchrun rank and run ``target``."""
    die_with_parent(parent)
    if "fork" in multiprocessing.get_all_start_methods():
        # a spawned process defaults to spawning its own children; start the data-loader workers
        # as in a torchrun rank (fork, the platform's default): at once, and dying with the rank
        # from their first instruction on (a spawned worker would first import torch, for seconds)
        multiprocessing.set_start_method("fork", force=True)
    import torch

    os.environ.update(RANK=str(rank), LOCAL_RANK=str(rank), WORLD_SIZE=str(world_size),
                      MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), OMP_NUM_THREADS="1")
    os.environ[SHARED_BATCH_ENV] = "1"
    if shared_file:
        os.environ[shm_sum.SHM_FILE_ENV] = shared_file
    torch.set_num_threads(1)
    status = int(target(payload) or 0)
    # The work is done (checkpoints are written atomically and the process group is shut down),
    # so leave without the interpreter's teardown: a C++ worker thread still joinable there (the
    # Gloo backend's) once aborted a finished rank ("terminate called without an active
    # exception", exit 134), failing a run that had completed. An exception still exits 1 above.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


def _stop(procs: List[multiprocessing.Process]) -> None:
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(10)
        if p.is_alive():
            p.kill()
            p.join()


def launch(world_size: int, target: Callable[[Any], int], payload: Any) -> int:
    """Run ``target(payload)`` in ``world_size`` new processes (one thread each) forming one job.

    ``target`` must be a module-level function (the processes are spawned, not forked: a
    forked copy of a process that already ran torch threads can deadlock). Returns 0 when
    every process ended with 0, else the first non-zero exit status (the others are stopped).
    """
    ctx = multiprocessing.get_context("spawn")
    port, parent = _free_port(), os.getpid()
    shared_file = shm_sum.create_file(world_size) if shm_sum.supported() else None
    procs = [ctx.Process(target=_entry, args=(r, world_size, port, parent, str(shared_file or ""), target, payload),
                         daemon=False)
             for r in range(world_size)]
    try:
        for p in procs:
            p.start()
        running = list(procs)
        while running:
            for sentinel in multiprocessing.connection.wait([p.sentinel for p in running]):
                done = next(p for p in running if p.sentinel == sentinel)
                done.join()
                running.remove(done)
                if done.exitcode != 0:
                    _stop(running)
                    return done.exitcode if done.exitcode > 0 else 128 - done.exitcode
        return 0
    finally:
        _stop(procs)
        if shared_file is not None:
            shared_file.unlink(missing_ok=True)
