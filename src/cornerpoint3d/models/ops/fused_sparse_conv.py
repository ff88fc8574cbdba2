"""Sparse convolution on CPU tensors with fused gather-multiply-scatter kernels.

Why: spconv's CPU path (2.3.8) runs each convolution as a loop over the kernel's
27 offsets: a gather of the voxels having a neighbour at that offset into a buffer,
a ``torch.mm`` with the offset's ``(C_in, C_out)`` kernel, a scatter-add into the
output; the backward pass runs two such loops (input and weight gradients). With
the CPU recipes' 8-32 channels those products are tiny and every step streams a
buffer through memory: a cProfile of the sparse backbone's forward and backward
(batch 2) has 981 ``torch.mm``, 954 gathers and 636 scatters taking 68 % of it.

What: the same convolution over the same *rulebook* (spconv's ``indice_pairs``: per
kernel offset k, the pairs (input row i, output row o) it connects), in two C++
kernels (``sparse_conv_kernels.cpp``) that walk the pairs once each with nothing
materialised in between:

- forward: ``out[o] += x[i] @ W_k`` for every pair;
- input gradient: the same kernel, ``dx[i] += dout[o] @ W_k^T``;
- weight gradient: ``dW_k += x[i]^T dout[o]``.

Where no gradient is needed, :func:`bfloat16_products` runs the forward product in bfloat16 on
the CPU's AMX tiles instead (a frozen first stage under a RoI head; float32 sums).

The rulebook itself comes from ``cp3d_rulebook`` in the same file (:func:`rulebook`, which
``get_indice_pairs`` dispatches to): sorted rows merged for submanifold layers, a dense
table for strided ones, a hash map where the input is unsorted or the grid too large.

The channel counts are template constants for the common sizes, so a row's
accumulators and (for narrow layers) the offset's kernel stay in vector registers.
The kernels run on one thread in a fixed order, so the result is the same on every
run and for any ``torch.set_num_threads`` (spconv's CPU scatter needs a serial
workaround for that, :mod:`cornerpoint3d.models.spconv_compat`). The sums run in
another order than spconv's loop: outputs agree with spconv to float rounding (about
1e-6 relative), not bit for bit.

Build: on first use, ``g++ -O3 -march=native`` (``$CXX`` to change) compiles the
source in about 2 s into :func:`kernel_cache_dir`, keyed by the source, the flags and
the CPU; ctypes loads it. Without a compiler, spconv's loop runs (one warning).

Where it pays: layers up to :data:`MAX_FUSED_PRODUCT` = C_in x C_out (32 x 32, every layer of the CPU recipes); wider layers do
enough arithmetic per pair that spconv's matrix products win, and stay on spconv
(``benchmarks/sparse_conv_speed.py`` times both).

Weights keep spconv 2.x's KRSC layout ``(C_out, kz, ky, kx, C_in)``: checkpoints are
unchanged. The pair lists depend only on the rulebook: layers sharing an
``indice_key`` share one rulebook tensor, and its lists are built once
(:func:`pair_lists`, kept for the rulebook's lifetime).
"""

from __future__ import annotations

import contextvars
import ctypes
import hashlib
import logging
import math
import os
import platform
import subprocess
import tempfile
import weakref
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numba
import numpy as np
import torch

#: the widest layer (C_in x C_out) run by the fused kernels; wider ones stay on spconv
MAX_FUSED_PRODUCT = 1024


@dataclass(frozen=True)
class PairLists:
    """A rulebook as flat pair lists grouped by kernel offset.

    Attributes:
        rows_in, rows_out: ``(P,)`` int32 input and output row of every pair.
        start: ``(K + 1,)`` int64, offset k's pairs are ``start[k]:start[k + 1]``
            (a submanifold convolution's centre offset holds the identity pairs).
    """

    rows_in: np.ndarray
    rows_out: np.ndarray
    start: np.ndarray

    @property
    def kernel_volume(self) -> int:
        return self.start.shape[0] - 1


def _valid_counts(indice_pair_num: np.ndarray, subm: bool) -> np.ndarray:
    """Pairs per offset. spconv's submanifold rulebook is symmetric and only the counts
    of the offsets before the centre are filled in reliably: offset k past the centre
    has the count of its mirror K-1-k (the rule spconv's own CPU loop applies)."""
    counts = indice_pair_num.astype(np.int64).copy()
    if subm:
        centre = counts.shape[0] // 2
        counts[centre + 1:] = counts[:centre][::-1]
    return counts


@numba.njit(cache=True)
def _flatten_pairs(indice_pairs: np.ndarray, counts: np.ndarray, centre: int, n_rows: int, n_out: int):
    k_total = indice_pairs.shape[1]
    start = np.zeros(k_total + 1, np.int64)
    for k in range(k_total):
        start[k + 1] = start[k] + (n_rows if k == centre else counts[k])
    rows_in = np.empty(start[k_total], np.int32)
    rows_out = np.empty(start[k_total], np.int32)
    for k in range(k_total):
        s = start[k]
        if k == centre:
            for p in range(n_rows):
                rows_in[s + p] = p
                rows_out[s + p] = p
        else:
            for p in range(counts[k]):
                i, o = indice_pairs[0, k, p], indice_pairs[1, k, p]
                if i < 0 or o < 0 or i >= n_rows or o >= n_out:
                    return rows_in, rows_out, start, k  # a count past the pairs, or a row out of range
                rows_in[s + p] = i
                rows_out[s + p] = o
    return rows_in, rows_out, start, -1


def build_pair_lists(indice_pairs: torch.Tensor, indice_pair_num: torch.Tensor, n_rows: int, subm: bool,
                     n_out: int) -> PairLists:
    """Flat pair lists from spconv's rulebook.

    Args:
        indice_pairs: ``(2, K, cap)`` int32, ``[0, k, :n_k]`` input rows and ``[1, k, :n_k]``
            output rows of offset k's pairs (spconv's native layout).
        indice_pair_num: ``(K,)`` pairs per offset.
        n_rows: input rows.
        subm: a submanifold convolution: the centre offset pairs every row with itself
            (spconv leaves it out of the rulebook and runs it as a plain product).
        n_out: output rows.

    Raises:
        ValueError: the rulebook names a row outside the tensors, or counts more pairs than it holds
            (the kernels would write outside their arrays).
    """
    pairs = indice_pairs.numpy()
    k_total = pairs.shape[1]
    counts = _valid_counts(indice_pair_num.numpy(), subm)
    centre = k_total // 2 if subm else -1
    rows_in, rows_out, start, bad = _flatten_pairs(pairs, counts, centre, n_rows, n_out)
    if bad >= 0:
        raise ValueError(f"invalid rulebook at kernel offset {bad}: {counts[bad]} pairs counted, but a pair is "
                         f"missing or names a row outside the {n_rows} inputs / {n_out} outputs")
    return PairLists(rows_in=rows_in, rows_out=rows_out, start=start)


# id(rulebook tensor) -> (weak reference to it, (n_rows, subm, n_out), lists). The entry goes
# when spconv frees the rulebook (the end of a batch); the weak reference also guards
# against a new tensor reusing a freed one's id. (Not a WeakKeyDictionary: that compares
# keys with ==, which a tensor answers elementwise.)
_LISTS: Dict[int, Tuple["weakref.ref[torch.Tensor]", Tuple[int, bool, int], PairLists]] = {}


def pair_lists(indice_pairs: torch.Tensor, indice_pair_num: torch.Tensor, n_rows: int, subm: bool,
               n_out: int) -> PairLists:
    """:func:`build_pair_lists`, built once per rulebook tensor."""
    key = (n_rows, subm, n_out)
    ident = id(indice_pairs)
    hit = _LISTS.get(ident)
    if hit is not None and hit[0]() is indice_pairs and hit[1] == key:
        return hit[2]
    lists = build_pair_lists(indice_pairs, indice_pair_num, n_rows, subm, n_out)

    def forget(ref: "weakref.ref[torch.Tensor]", ident: int = ident) -> None:
        entry = _LISTS.get(ident)
        if entry is not None and entry[0] is ref:
            del _LISTS[ident]

    _LISTS[ident] = (weakref.ref(indice_pairs, forget), key, lists)
    return lists


# ----------------------------------------------------------------------------- kernels

#: the C++ source of the kernels, next to this module
KERNEL_SOURCE = Path(__file__).with_name("sparse_conv_kernels.cpp")
_KERNELS_VERSION = 5  # bump with cp3d_kernels_version() when the C interface changes
_COMPILE_FLAGS = ("-O3", "-march=native", "-shared", "-fPIC", "-std=c++17")
_lib: Dict[str, object] = {}
log = logging.getLogger(__name__)


def kernel_cache_dir() -> Path:
    """Where the compiled kernels are kept: ``$CORNERPOINT3D_CACHE/kernels``, else
    ``$XDG_CACHE_HOME/cornerpoint3d/kernels`` (``~/.cache/cornerpoint3d/kernels``)."""
    root = os.environ.get("CORNERPOINT3D_CACHE")
    if root:
        return Path(root) / "kernels"
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "cornerpoint3d" / "kernels"


def _cpu_identity() -> str:
    """The CPU model and instruction-set flags: ``-march=native`` code is only reused on the same kind of CPU."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.machine() + platform.processor()
    lines = [ln for ln in text.splitlines() if ln.startswith(("model name", "flags", "Features"))]
    return platform.machine() + "".join(sorted(set(lines)))


def compiler() -> str:
    """The C++ compiler: ``$CXX``, else ``g++``."""
    return os.environ.get("CXX", "g++")


def _compile(out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:  # same file system: the rename is atomic
        built = Path(tmp) / out.name
        cmd = [compiler(), *_COMPILE_FLAGS, "-o", str(built), str(KERNEL_SOURCE)]
        done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stdout[-2000:]}")
        os.replace(built, out)


def load_kernels() -> Optional[ctypes.CDLL]:
    """The compiled kernels, built on first use into :func:`kernel_cache_dir` (a few seconds);
    ``None`` where they cannot be built (no C++ compiler): then spconv's loop runs, and a
    warning says why once per process."""
    if "lib" in _lib:
        return _lib["lib"]  # type: ignore[return-value]
    lib = None
    try:
        digest = hashlib.sha256(KERNEL_SOURCE.read_bytes() + " ".join((compiler(), *_COMPILE_FLAGS)).encode()
                                + _cpu_identity().encode()).hexdigest()[:16]
        path = kernel_cache_dir() / f"sparse_conv_kernels-{digest}.so"
        if not path.exists():
            _compile(path)
        lib = ctypes.CDLL(str(path))
        ptr = ctypes.c_void_p
        for fn in (lib.cp3d_pair_product, lib.cp3d_weight_grad):
            fn.argtypes = [ctypes.c_int, ctypes.c_int, ptr, ptr, ptr, ptr, ptr, ctypes.c_int64, ptr]
            fn.restype = ctypes.c_int
        lib.cp3d_rulebook.argtypes = [ptr, ctypes.c_int64, ptr, ptr, ptr, ptr, ptr, ptr, ctypes.c_int, ctypes.c_int64,
                                      ptr, ptr, ptr]
        lib.cp3d_rulebook.restype = ctypes.c_int64
        lib.cp3d_batchnorm_act.argtypes = [ptr, ctypes.c_int64, ctypes.c_int, ptr, ptr, ptr, ptr, ctypes.c_float, ptr,
                                           ctypes.c_int]
        lib.cp3d_batchnorm_act.restype = None
        lib.cp3d_pair_product_bf16.argtypes = lib.cp3d_pair_product.argtypes
        lib.cp3d_pair_product_bf16.restype = ctypes.c_int
        lib.cp3d_bfloat16_products.argtypes = []
        lib.cp3d_bfloat16_products.restype = ctypes.c_int
        if lib.cp3d_kernels_version() != _KERNELS_VERSION:
            raise RuntimeError(f"{path} is version {lib.cp3d_kernels_version()}, expected {_KERNELS_VERSION}")
    except (OSError, RuntimeError, AttributeError) as e:
        log.warning("fused CPU sparse convolutions unavailable, spconv's loop runs instead: %s", e)
        lib = None
    _lib["lib"] = lib
    return lib


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


def _pair_product(lib, a: np.ndarray, w: np.ndarray, rows_a: np.ndarray, rows_b: np.ndarray, start: np.ndarray,
                  out: np.ndarray) -> None:
    """``out[rows_b[p]] += a[rows_a[p]] @ w[k]`` for every offset k's pairs (``w``: ``(K, A, B)``)."""
    lib.cp3d_pair_product(w.shape[1], w.shape[2], _ptr(a), _ptr(w), _ptr(rows_a), _ptr(rows_b), _ptr(start),
                          w.shape[0], _ptr(out))


def conv_output_shape(shape: Sequence[int], ksize: Sequence[int], stride: Sequence[int], padding: Sequence[int],
                      dilation: Sequence[int]) -> List[int]:
    """Output ``(D, H, W)`` of a (non-transposed) convolution, per axis ``(n + 2p - d (k - 1) - 1) // s + 1``."""
    return [(n + 2 * p - d * (k - 1) - 1) // s + 1 for n, k, s, p, d in zip(shape, ksize, stride, padding, dilation)]


def _outputs_per_input(k: int, s: int, d: int) -> int:
    """At most how many outputs one input reaches along an axis: the offsets k' with
    ``(i + p - k' d) % s == 0`` are every ``s / gcd(s, d)``-th one."""
    return -(-k // (s // math.gcd(s, d)))


def rulebook(indices: torch.Tensor, batch_size: int, spatial_shape: Sequence[int], ksize: Sequence[int],
             stride: Sequence[int], padding: Sequence[int], dilation: Sequence[int],
             subm: bool) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A convolution's rulebook in spconv's native format, from the C++ kernel (CPU tensors).

    Args:
        indices: ``(N, 4)`` int32 voxel indices ``(batch, z, y, x)``, unique.
        batch_size: frames; spatial_shape: the input ``(D, H, W)``.
        ksize, stride, padding, dilation: per axis ``(z, y, x)``.
        subm: a submanifold convolution (outputs = inputs; the kernel centred on each voxel
            whatever ``padding`` and ``stride`` say, as spconv does).

    Returns:
        ``(out_indices (N_out, 4) int32, indice_pairs (2, K, N) int32, indice_pair_num (K,) int32)``, as
        ``spconv.pytorch.ops.get_indice_pairs`` returns them (for a submanifold convolution, ``indices``
        itself is the output indices), except that entries past ``indice_pair_num[k]`` are left
        unwritten where spconv fills them with -1 (no reader looks past the counts).
    """
    lib = load_kernels()
    if lib is None:
        raise RuntimeError("the fused sparse-convolution kernels are not built (see load_kernels)")
    if subm:
        if any(k % 2 == 0 for k in ksize):
            raise ValueError(f"a submanifold convolution needs odd kernel sizes, got {list(ksize)}")
        # spconv centres a submanifold kernel whatever the padding argument says
        padding = [(k // 2) * d for k, d in zip(ksize, dilation)]
        stride = [1] * len(ksize)
    idx = indices.to(torch.int32).contiguous()
    n = idx.shape[0]
    out_shape = list(spatial_shape) if subm else conv_output_shape(spatial_shape, ksize, stride, padding, dilation)
    if any(v <= 0 for v in out_shape):
        raise ValueError(f"the convolution's output shape {out_shape} is empty (input {list(spatial_shape)})")
    kvol = int(np.prod(ksize))
    # only the first counts[k] pairs of offset k are written and read: no fill (8.6 MB for 40k voxels)
    pairs = torch.empty((2, kvol, n), dtype=torch.int32)
    counts = torch.zeros(kvol, dtype=torch.int32)
    capacity = n if subm else n * int(np.prod([_outputs_per_input(k, s, d) for k, s, d in zip(ksize, stride, dilation)]))
    out_idx = torch.empty((0 if subm else capacity, 4), dtype=torch.int32)
    arr = lambda *v: np.ascontiguousarray(v, dtype=np.int32)  # noqa: E731
    shapes = [arr(*spatial_shape), arr(*out_shape), arr(*ksize), arr(*stride), arr(*padding), arr(*dilation)]
    n_out = lib.cp3d_rulebook(idx.data_ptr(), n, *[_ptr(a) for a in shapes], int(subm), capacity,
                              out_idx.data_ptr() if not subm else 0, pairs.data_ptr(), counts.data_ptr())
    if n_out < 0:  # cannot happen with the bound above; a guard against a wrong bound, not a fallback
        raise RuntimeError(f"more than {capacity} outputs for {n} inputs")
    return (idx if subm else out_idx[:n_out].clone()), pairs, counts


class FusedSparseConv(torch.autograd.Function):
    """A sparse convolution over :class:`PairLists` (see the module docstring)."""

    @staticmethod
    def forward(ctx, features: torch.Tensor, weight: torch.Tensor, lists: PairLists, n_out: int) -> torch.Tensor:
        lib = load_kernels()
        c_out, c_in = weight.shape[0], weight.shape[-1]
        w_kio = weight.detach().reshape(c_out, -1, c_in).permute(1, 2, 0).contiguous()  # (K, C_in, C_out)
        out = torch.zeros(n_out, c_out, dtype=features.dtype)
        _pair_product(lib, features.detach().numpy(), w_kio.numpy(), lists.rows_in, lists.rows_out, lists.start,
                      out.numpy())
        ctx.save_for_backward(features, weight)
        ctx.lists = lists
        return out

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        lib = load_kernels()
        features, weight = ctx.saved_tensors
        lists: PairLists = ctx.lists
        c_out, c_in = weight.shape[0], weight.shape[-1]
        g = grad_out.detach().contiguous().numpy()
        grad_features = grad_weight = None
        if ctx.needs_input_grad[0]:
            w_koi = weight.detach().reshape(c_out, -1, c_in).permute(1, 0, 2).contiguous()  # (K, C_out, C_in)
            grad_features = torch.zeros_like(features)
            _pair_product(lib, g, w_koi.numpy(), lists.rows_out, lists.rows_in, lists.start, grad_features.numpy())
        if ctx.needs_input_grad[1]:
            dw_kio = np.zeros((lists.kernel_volume, c_in, c_out), dtype=np.float32)
            x = features.detach().numpy()
            lib.cp3d_weight_grad(c_in, c_out, _ptr(x), _ptr(g), _ptr(lists.rows_in), _ptr(lists.rows_out),
                                 _ptr(lists.start), lists.kernel_volume, _ptr(dw_kio))
            grad_weight = torch.from_numpy(dw_kio).permute(2, 0, 1).reshape(weight.shape).contiguous()
        return grad_features, grad_weight, None, None


def fusable(features: torch.Tensor, weight: torch.Tensor) -> bool:
    """Whether a convolution takes the fused path: CPU float32 tensors, C_in x C_out up to
    :data:`MAX_FUSED_PRODUCT`, and the kernels built (:func:`load_kernels`)."""
    return (features.device.type == "cpu" and features.dtype == torch.float32 and weight.dtype == torch.float32
            and weight.device.type == "cpu" and weight.shape[0] * weight.shape[-1] <= MAX_FUSED_PRODUCT
            and load_kernels() is not None)


# ----------------------------------------------------------------------------- bfloat16 products

_BFLOAT16 = contextvars.ContextVar("cornerpoint3d_bfloat16_products", default=False)
#: the narrowest layer the bfloat16 products run: below 16 channels in or out a pair's product is
#: too small to repay the tiles' gather and scatter, and the float32 kernels are faster
MIN_BFLOAT16_CHANNELS = 16
#: (C_in, C_out) -> whether the bfloat16 kernel passed its check (:func:`_bfloat16_matches`)
_BFLOAT16_CHECKED: Dict[Tuple[int, int], bool] = {}


@contextmanager
def bfloat16_products(enabled: bool = True) -> Iterator[None]:
    """Within it, a fused convolution that needs no gradient multiplies in bfloat16 where the CPU
    has AMX tiles (:func:`bfloat16_products_available`): the features and the kernel rounded to
    bfloat16 (to nearest even), the products summed in float32 and the output float32 (a relative
    difference of about 2^-9 per product from the float32 path). Elsewhere, and for every
    convolution that needs a gradient, the float32 kernels run unchanged. For a frozen first stage
    (:class:`~cornerpoint3d.models.detectors.two_stage.TwoStageDetector`), whose products are most
    of a RoI head's training step; ``sparse_conv_kernels.cpp`` describes the kernel."""
    token = _BFLOAT16.set(enabled)
    try:
        yield
    finally:
        _BFLOAT16.reset(token)


def bfloat16_products_available() -> bool:
    """Whether :func:`bfloat16_products` changes anything here: the kernels built with AMX (``-march=native``
    on a CPU with AMX-BF16) and the tile state granted by the operating system."""
    lib = load_kernels()
    return lib is not None and bool(lib.cp3d_bfloat16_products())


def _bfloat16_product(lib, a: np.ndarray, w: np.ndarray, lists: PairLists, n_out: int) -> np.ndarray:
    out = np.zeros((n_out, w.shape[2]), dtype=np.float32)
    ran = lib.cp3d_pair_product_bf16(w.shape[1], w.shape[2], _ptr(a), _ptr(w), _ptr(lists.rows_in),
                                     _ptr(lists.rows_out), _ptr(lists.start), w.shape[0], _ptr(out))
    if not ran:
        raise RuntimeError("the bfloat16 products are not available (see bfloat16_products_available)")
    return out


def _bfloat16_matches(lib, c_in: int, c_out: int) -> bool:
    """The bfloat16 kernel against float64 sums of the same bfloat16-rounded numbers, on random
    features and a rulebook with partial blocks and an empty offset: within float32 summation error."""
    gen = torch.Generator().manual_seed(c_in * 1000 + c_out)
    rows = 70
    a = torch.randn(rows, c_in, generator=gen)
    w = torch.randn(4, c_in, c_out, generator=gen)
    counts = [37, 0, 16, 70]
    rows_in = np.concatenate([torch.randperm(rows, generator=gen)[:n].numpy() for n in counts]).astype(np.int32)
    rows_out = np.concatenate([torch.randperm(rows, generator=gen)[:n].numpy() for n in counts]).astype(np.int32)
    lists = PairLists(rows_in=rows_in, rows_out=rows_out, start=np.cumsum([0] + counts).astype(np.int64))
    got = torch.from_numpy(_bfloat16_product(lib, a.numpy(), w.numpy(), lists, rows)).double()
    ab, wb = a.bfloat16().double(), w.bfloat16().double()
    want, bound = torch.zeros(rows, c_out, dtype=torch.float64), torch.zeros(rows, c_out, dtype=torch.float64)
    for k in range(len(counts)):
        p = slice(int(lists.start[k]), int(lists.start[k + 1]))
        want.index_add_(0, torch.from_numpy(rows_out[p]).long(), ab[torch.from_numpy(rows_in[p]).long()] @ wb[k])
        bound.index_add_(0, torch.from_numpy(rows_out[p]).long(),
                         ab[torch.from_numpy(rows_in[p]).long()].abs() @ wb[k].abs())
    return bool(((got - want).abs() <= bound * (c_in + 2) * 2.0 ** -23).all())


def _bfloat16_conv(features: torch.Tensor, weight: torch.Tensor, lists: PairLists,
                   n_out: int) -> Optional[torch.Tensor]:
    """The convolution in bfloat16 products, or ``None`` where they are unavailable or failed their check."""
    lib = load_kernels()
    if lib is None or not lib.cp3d_bfloat16_products():
        return None
    c_out, c_in = weight.shape[0], weight.shape[-1]
    if min(c_in, c_out) < MIN_BFLOAT16_CHANNELS:
        return None
    if (c_in, c_out) not in _BFLOAT16_CHECKED:
        _BFLOAT16_CHECKED[(c_in, c_out)] = ok = _bfloat16_matches(lib, c_in, c_out)
        if not ok:
            log.warning("the bfloat16 sparse-convolution kernel disagrees with its reference for %d -> %d channels: "
                        "those convolutions run in float32", c_in, c_out)
    if not _BFLOAT16_CHECKED[(c_in, c_out)]:
        return None
    w_kio = weight.detach().reshape(c_out, -1, c_in).permute(1, 2, 0).contiguous()  # (K, C_in, C_out)
    return torch.from_numpy(_bfloat16_product(lib, features.detach().numpy(), w_kio.numpy(), lists, n_out))


def fused_sparse_conv(features: torch.Tensor, weight: torch.Tensor, indice_pairs: torch.Tensor,
                      indice_pair_num: torch.Tensor, num_activate_out: int, subm: bool) -> torch.Tensor:
    """A sparse convolution over spconv's rulebook, on CPU tensors.

    Args:
        features: ``(N_in, C_in)`` input features.
        weight: ``(C_out, kz, ky, kx, C_in)`` kernel (spconv's KRSC layout).
        indice_pairs, indice_pair_num: spconv's rulebook (see :func:`build_pair_lists`).
        num_activate_out: N_out, rows of the output.
        subm: a submanifold convolution.

    Returns:
        ``(N_out, C_out)`` output features.
    """
    if not features.is_contiguous():
        features = features.contiguous()
    lists = pair_lists(indice_pairs, indice_pair_num, features.shape[0], subm, int(num_activate_out))
    if _BFLOAT16.get() and not (torch.is_grad_enabled() and (features.requires_grad or weight.requires_grad)):
        out = _bfloat16_conv(features, weight, lists, int(num_activate_out))
        if out is not None:
            return out
    return FusedSparseConv.apply(features, weight, lists, int(num_activate_out))
