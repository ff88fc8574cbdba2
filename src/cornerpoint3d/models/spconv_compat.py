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

Second CPU defect, fixed on every machine: ``SpconvOps.scatter_add_cpu`` (used by
the CPU forward *and* backward of every sparse conv) is not thread safe. With more
than one torch thread its result changes from call to call (measured here: a
``SubMConv3d`` on 20k voxels differed by up to 0.6 between two identical calls with
2 threads, and by exactly 0 with 1 thread), i.e. silently wrong features. The fix
runs that one scatter single-threaded (it is memory-bound; the matrix products
around it keep all threads) through a thin proxy in ``spconv.pytorch.ops``, the
only spconv module that calls it. CUDA tensors never take that path.

Third, a speed-up, on CPU tensors only: the rulebooks (which voxel feeds which at each
kernel offset) and the convolutions up to C_in x C_out = 32 x 32 run in fused C++
kernels (:mod:`cornerpoint3d.models.ops.fused_sparse_conv`) instead of spconv's hash
and its loop over the 27 kernel offsets, with spconv's weights and rulebook format.
The environment variable ``CORNERPOINT3D_SPARSE_CONV=spconv`` (or :func:`sparse_conv_backend`)
brings back spconv's loop everywhere, e.g. to time or compare against it.

Use :func:`import_spconv` instead of ``import spconv.pytorch``.
"""

from __future__ import annotations

import importlib
import os
from contextlib import contextmanager
from types import ModuleType
from typing import Callable, Iterator, List, Optional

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


#: SpconvOps methods that must run with one thread (see the module docstring)
_SERIAL_CPU_OPS = ("scatter_add_cpu",)


class _SerialCpuOps:
    """Stands in for ``SpconvOps`` in ``spconv.pytorch.ops``: the thread-unsafe CPU ops
    run with ``torch.set_num_threads(1)``, everything else is SpconvOps itself."""

    def __init__(self, ops: object):
        self._ops = ops

    def __getattr__(self, name: str):
        attr = getattr(self._ops, name)
        if name not in _SERIAL_CPU_OPS:
            return attr

        def serial(*args, **kwargs):
            threads = torch.get_num_threads()
            if threads == 1:
                return attr(*args, **kwargs)
            torch.set_num_threads(1)
            try:
                return attr(*args, **kwargs)
            finally:
                torch.set_num_threads(threads)

        return serial


def _patch_cpu_scatter() -> None:
    ops = importlib.import_module("spconv.pytorch.ops")
    if not isinstance(ops.SpconvOps, _SerialCpuOps):
        ops.SpconvOps = _SerialCpuOps(ops.SpconvOps)


#: CPU sparse convolutions: "fused" (this project's kernels where they pay) or "spconv" (its offset loop)
SPARSE_CONV_BACKENDS = ("fused", "spconv")
_backend = {"cpu": os.environ.get("CORNERPOINT3D_SPARSE_CONV", "fused")}


def _check_backend(name: str) -> str:
    if name not in SPARSE_CONV_BACKENDS:
        raise ValueError(f"CORNERPOINT3D_SPARSE_CONV={name!r}: expected one of {', '.join(SPARSE_CONV_BACKENDS)}")
    return name


def cpu_sparse_conv_backend() -> str:
    """The backend CPU sparse convolutions use now."""
    return _check_backend(_backend["cpu"])


@contextmanager
def sparse_conv_backend(name: str) -> Iterator[None]:
    """Run CPU sparse convolutions with ``name`` (one of :data:`SPARSE_CONV_BACKENDS`) inside the block."""
    before = _backend["cpu"]
    _backend["cpu"] = _check_backend(name)
    try:
        yield
    finally:
        _backend["cpu"] = before


def _no_fused_epilogue(rest: tuple) -> bool:
    """No bias or activation fused into the call (spconv fuses them for CUDA inference only)."""
    bias = rest[2] if len(rest) > 2 else None
    act_type = rest[5] if len(rest) > 5 else None
    return bias is None and (act_type is None or getattr(act_type, "name", "None_") == "None_")


def _dispatching(stock: Callable, subm: bool) -> Callable:
    from cornerpoint3d.models.ops.fused_sparse_conv import fusable, fused_sparse_conv

    def conv(features, filters, indice_pairs, indice_pair_num, num_activate_out, *rest):
        if cpu_sparse_conv_backend() == "fused" and fusable(features, filters) and _no_fused_epilogue(rest):
            return fused_sparse_conv(features, filters, indice_pairs, indice_pair_num, num_activate_out, subm)
        return stock(features, filters, indice_pairs, indice_pair_num, num_activate_out, *rest)

    conv.stock = stock  # type: ignore[attr-defined]
    return conv


def _rulebook_dispatching(stock: Callable) -> Callable:
    from cornerpoint3d.models.ops.fused_sparse_conv import load_kernels, rulebook

    def get_indice_pairs(indices, batch_size, spatial_shape, algo, ksize, stride, padding, dilation, out_padding,
                         subm=False, transpose=False, *rest, **kwargs):
        if (cpu_sparse_conv_backend() == "fused" and indices.device.type == "cpu" and indices.shape[1] == 4
                and not transpose and getattr(algo, "name", "") == "Native" and not rest and not kwargs
                and load_kernels() is not None):
            return rulebook(indices, batch_size, spatial_shape, ksize, stride, padding, dilation, subm)
        return stock(indices, batch_size, spatial_shape, algo, ksize, stride, padding, dilation, out_padding,
                     subm, transpose, *rest, **kwargs)

    get_indice_pairs.stock = stock  # type: ignore[attr-defined]
    return get_indice_pairs


def _patch_cpu_conv() -> None:
    """Route ``spconv.pytorch.functional``'s submanifold and strided convolutions and
    ``spconv.pytorch.ops.get_indice_pairs`` (called by name from ``spconv.pytorch.conv``
    at every forward) through the dispatchers above."""
    fsp = importlib.import_module("spconv.pytorch.functional")
    for name, subm in (("indice_subm_conv", True), ("indice_conv", False)):
        fn = getattr(fsp, name)
        if not hasattr(fn, "stock"):
            setattr(fsp, name, _dispatching(fn, subm))
    ops = importlib.import_module("spconv.pytorch.ops")
    if not hasattr(ops.get_indice_pairs, "stock"):
        ops.get_indice_pairs = _rulebook_dispatching(ops.get_indice_pairs)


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
    _patch_cpu_scatter()
    _patch_cpu_conv()
    cpu_sparse_conv_backend()  # a bad CORNERPOINT3D_SPARSE_CONV fails here, at import
    return spconv


def cpu_patch_applied() -> bool:
    """Whether this process patched spconv for CPU backward passes."""
    return bool(_patched)
