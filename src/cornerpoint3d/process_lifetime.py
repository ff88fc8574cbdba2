"""Child processes that end with their parent: no orphan survives a killed command.

A SIGKILL of ``cornerpoint3d train`` or ``test`` runs no cleanup code, so every process the
command starts (the launched training ranks, the data-loader workers, study steps, the
simulator's generation workers) asks the kernel to signal it when its parent dies (Linux
``prctl(PR_SET_PDEATHSIG)``, see prctl(2)).
Data-loader workers get it from their ``worker_init_fn`` (:func:`worker_dies_with`), before
they load a frame; torch's own check that the parent is alive only runs between batches.
Elsewhere (no ``prctl``) a child is stopped by its parent's own cleanup only.
"""

from __future__ import annotations

import ctypes
import functools
import os
import signal
from typing import Callable, Optional

PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int, sig: int = signal.SIGKILL) -> None:
    """Have the kernel send ``sig`` (SIGKILL) to this process when its parent dies (Linux); exit
    at once if it already has (``parent``: the PID the parent had, taken in the parent)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig))
    except (AttributeError, OSError):  # no prctl: the parent's own cleanup still stops us
        pass
    if os.getppid() != parent:
        os._exit(1)


def _worker_start(worker_id: int, parent: int, then: Optional[Callable[[int], None]]) -> None:
    die_with_parent(parent)
    if then is not None:
        then(worker_id)


def worker_dies_with(parent: int, then: Optional[Callable[[int], None]] = None) -> Callable[[int], None]:
    """A DataLoader ``worker_init_fn`` (picklable: workers may be spawned) that ties the worker's
    life to ``parent`` (the PID of the process making the loader), then calls ``then(worker_id)``."""
    return functools.partial(_worker_start, parent=parent, then=then)
