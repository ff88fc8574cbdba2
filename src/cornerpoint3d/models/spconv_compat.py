"""Import spconv, and make its CPU build trainable on machines without CUDA.

What fails (spconv 2.3.8, CPU wheel, torch without CUDA): the forward pass of
``SubMConv3d``/``SparseConv3d`` works, but the backward pass
(``spconv.pytorch.ops.indice_conv_backward``, also the implicit-GEMM and
max-pool paths) calls ``spconv.pytorch.cppcore.get_current_stream()``, i.e.
``torch.cuda.current_stream().cuda_stream``, *before* it branches on the
device; without CUDA torch raises ``AssertionError: Torch not compiled with
CUDA enabled``. On the CPU branch the stream value is never used.

The fix: only when ``torch.cuda.is_available()`` is False, replace the
``get_current_stream`` name in the spconv modules that imported it by a
function returning 0 (the null stream handle, which the CPU code ignores).
With CUDA available nothing is touched, so GPU users run stock spconv.

Use :func:`import_spconv` instead of ``import spconv.pytorch``.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Callable, List, Optional

import torch

from cornerpoint3d.errors import MissingDependencyError

#: spconv modules that bind ``get_current_stream`` at import (``from cppcore import ...``).
_MODULES_USING_STREAM = (
    "spconv.pytorch.cppcore",
    "spconv.pytorch.ops",
    "spconv.pytorch.hash",
    "spconv.pytorch.utils",
)

_patched: List[str] = []
#: spconv's own ``get_current_stream`` (kept so tests can show what fails without the patch)
stock_get_current_stream: Optional[Callable[[], int]] = None


def _null_stream() -> int:
    """CPU stand-in for ``torch.cuda.current_stream().cuda_stream``: the null stream handle."""
    return 0


def _patch_cpu_stream() -> List[str]:
    """Point every spconv ``get_current_stream`` at :func:`_null_stream`; returns the modules patched."""
    global stock_get_current_stream
    done = []
    for name in _MODULES_USING_STREAM:
        try:
            mod = importlib.import_module(name)
        except ImportError:  # a module that a future spconv renamed: nothing to patch there
            continue
        if hasattr(mod, "get_current_stream"):
            if name.endswith(".cppcore"):
                stock_get_current_stream = mod.get_current_stream
            mod.get_current_stream = _null_stream  # type: ignore[attr-defined]
            done.append(name)
    return done


def import_spconv(cuda_available: Callable[[], bool] = torch.cuda.is_available) -> ModuleType:
    """Return ``spconv.pytorch``, patched for CPU-only backward passes when CUDA is absent.

    Raises:
        MissingDependencyError: spconv is not installed (with the package to install).
    """
    try:
        spconv = importlib.import_module("spconv.pytorch")
    except ImportError as e:
        raise MissingDependencyError(
            "the detectors need spconv 2.x: `pip install spconv` on CPU-only machines, or the "
            "build matching your CUDA (e.g. `pip install spconv-cu120` for CUDA 12.x) on GPU "
            f"machines ({e})"
        ) from None
    if not cuda_available() and not _patched:
        _patched.extend(_patch_cpu_stream())
    return spconv


def cpu_patch_applied() -> bool:
    """Whether this process patched spconv for CPU backward passes."""
    return bool(_patched)
