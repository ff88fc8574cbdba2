"""On-disk caching of numba kernels that call each other across modules, without stale code.

numba's ``cache=True`` checks only the source file of the cached function
itself. A cached kernel in ``metrics/similarity.py`` that calls (and so compiles
in) ``geometry/closer_surface.py`` would keep running the *old* closer-surface
code after that file changes. :func:`kernel` is ``numba.njit(cache=True)`` with
the cache's freshness stamp extended by a content hash of every kernel module
(:data:`KERNEL_MODULES`), so changing any of them recompiles all of them.

The stamp lives on a numba-internal attribute; if a numba version lays it out
differently, the kernel is compiled in-process instead of cached (slower first
call, never stale).
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import Callable

import numba

_PACKAGE = Path(__file__).resolve().parents[1]

#: Every module holding cached kernels, relative to the package root.
KERNEL_MODULES = ("geometry/iou.py", "geometry/closer_surface.py", "geometry/released_overlap.py",
                  "metrics/similarity.py", "metrics/matching.py", "metrics/frame_steps.py", "models/ops/nms.py",
                  "geometry/kernel_cache.py")


@functools.lru_cache(maxsize=1)
def kernels_fingerprint() -> str:
    """SHA-256 of the contents of all :data:`KERNEL_MODULES` (read once per process)."""
    h = hashlib.sha256()
    for rel in KERNEL_MODULES:
        h.update(rel.encode())
        h.update((_PACKAGE / rel).read_bytes())
    return h.hexdigest()


def kernel(fn: Callable = None, **options) -> Callable:
    """``@kernel`` or ``@kernel(**njit_options)``: an ``njit(cache=True)`` kernel with a cross-module stamp."""
    if fn is None:
        return functools.partial(kernel, **options)
    dispatcher = numba.njit(cache=True, **options)(fn)
    try:
        cache_file = dispatcher._cache._cache_file
        cache_file._source_stamp = (cache_file._source_stamp, kernels_fingerprint())
    except AttributeError:
        from numba.core.caching import NullCache

        dispatcher._cache = NullCache()
    return dispatcher
