"""The bfloat16 products of the fused sparse convolutions (AMX tiles): against float64 sums of the
same rounded numbers, deterministic, used only where no gradient is needed, and checked before use."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch

import cornerpoint3d.models.ops.fused_sparse_conv as fsc
from cornerpoint3d.models.ops.fused_sparse_conv import PairLists, bfloat16_products, bfloat16_products_available

needs_amx = pytest.mark.skipif(not bfloat16_products_available(),
                               reason="the CPU has no AMX-BF16 tiles (or the kernels are not built)")


def _rulebook(rows: int, counts, seed: int) -> PairLists:
    """Random pairs per offset, each offset's output rows distinct (as a real rulebook's)."""
    g = torch.Generator().manual_seed(seed)
    rows_in = [torch.randint(0, rows, (n,), generator=g) for n in counts]
    rows_out = [torch.randperm(rows, generator=g)[:n] for n in counts]
    return PairLists(rows_in=torch.cat(rows_in).int().numpy(), rows_out=torch.cat(rows_out).int().numpy(),
                     start=np.cumsum([0, *counts]).astype(np.int64))


def _reference(a: torch.Tensor, w: torch.Tensor, lists: PairLists, rows: int, rounded: bool):
    """float64 sums of the products (of the bfloat16-rounded numbers where ``rounded``) and of their magnitudes."""
    if rounded:
        a, w = a.bfloat16(), w.bfloat16()
    a, w = a.double(), w.double()
    want = torch.zeros(rows, w.shape[2], dtype=torch.float64)
    size = torch.zeros_like(want)
    for k in range(w.shape[0]):
        p = slice(int(lists.start[k]), int(lists.start[k + 1]))
        i, o = torch.from_numpy(lists.rows_in[p]).long(), torch.from_numpy(lists.rows_out[p]).long()
        want.index_add_(0, o, a[i] @ w[k])
        size.index_add_(0, o, a[i].abs() @ w[k].abs())
    return want, size


@needs_amx
@pytest.mark.parametrize("c_in, c_out", [(16, 16), (16, 32), (32, 32), (32, 64), (64, 64), (64, 128), (128, 128),
                                         (3, 8), (5, 24), (40, 40), (33, 17)])
def test_the_products_are_float32_sums_of_bfloat16_rounded_numbers(c_in, c_out):
    rows = 90
    lists = _rulebook(rows, [37, 0, 16, 90, 1, 15], seed=c_in + c_out)  # partial blocks, an empty offset
    g = torch.Generator().manual_seed(1)
    a, w = torch.randn(rows, c_in, generator=g), torch.randn(6, c_in, c_out, generator=g)
    lib = fsc.load_kernels()
    got = torch.from_numpy(fsc._bfloat16_product(lib, a.numpy(), w.numpy(), lists, rows))
    assert got.dtype == torch.float32
    want, size = _reference(a, w, lists, rows, rounded=True)
    assert ((got.double() - want).abs() <= size * (c_in + 2) * 2.0 ** -23).all()
    exact, _ = _reference(a, w, lists, rows, rounded=False)
    assert (got.double() - exact).abs().max() > size.max() * (c_in + 2) * 2.0 ** -23  # the inputs were rounded
    again = torch.from_numpy(fsc._bfloat16_product(lib, a.numpy(), w.numpy(), lists, rows))
    assert torch.equal(got, again)  # the same bits on every run
    assert fsc._bfloat16_matches(lib, c_in, c_out)


def _conv_inputs(c_in: int, c_out: int, rows: int = 200, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    features = torch.randn(rows, c_in, generator=g)
    weight = torch.randn(c_out, 3, 3, 3, c_in, generator=g)  # spconv's KRSC layout
    lists = _rulebook(rows, [rows // 3] * 13 + [rows] + [rows // 3] * 13, seed)
    return features, weight, lists


def _spconv_rulebook(lists: PairLists, rows: int):
    """``lists`` as spconv's (2, K, rows) rulebook and counts (a strided layer's: no centre rule)."""
    k_total = lists.kernel_volume
    pairs = torch.full((2, k_total, rows), -1, dtype=torch.int32)
    counts = torch.zeros(k_total, dtype=torch.int32)
    for k in range(k_total):
        p = slice(int(lists.start[k]), int(lists.start[k + 1]))
        n = p.stop - p.start
        pairs[0, k, :n] = torch.from_numpy(lists.rows_in[p])
        pairs[1, k, :n] = torch.from_numpy(lists.rows_out[p])
        counts[k] = n
    return pairs, counts


@needs_amx
def test_only_convolutions_without_a_gradient_and_wide_enough_take_the_bfloat16_products():
    rows = 200
    for c_in, c_out, narrow in [(32, 32, False), (16, 32, False), (8, 16, True), (8, 8, True)]:
        features, weight, lists = _conv_inputs(c_in, c_out, rows)
        pairs, counts = _spconv_rulebook(lists, rows)
        plain = fsc.fused_sparse_conv(features, weight, pairs, counts, rows, subm=False)
        with bfloat16_products(), torch.no_grad():
            reduced = fsc.fused_sparse_conv(features, weight, pairs, counts, rows, subm=False)
        assert reduced.dtype == torch.float32
        if narrow:  # under 16 channels: the float32 kernels, bit for bit
            assert torch.equal(plain, reduced)
        else:
            assert 0 < (plain - reduced).abs().max() <= 0.02 * plain.abs().max()
        with bfloat16_products():  # a gradient is needed: the float32 kernels, bit for bit
            x = features.clone().requires_grad_(True)
            out = fsc.fused_sparse_conv(x, weight, pairs, counts, rows, subm=False)
            assert torch.equal(out, plain)
            out.sum().backward()
            assert x.grad is not None
        with bfloat16_products(False), torch.no_grad():
            assert torch.equal(fsc.fused_sparse_conv(features, weight, pairs, counts, rows, subm=False), plain)
        with torch.no_grad():  # outside the context: float32
            assert torch.equal(fsc.fused_sparse_conv(features, weight, pairs, counts, rows, subm=False), plain)


@needs_amx
def test_a_kernel_that_fails_its_check_leaves_the_float32_kernels_running(monkeypatch, caplog):
    """The check is not vacuous: products of the unrounded numbers (the float32 path) fail it."""
    lib = fsc.load_kernels()

    def float32_product(lib_, a, w, lists, n_out):
        out = np.zeros((n_out, w.shape[2]), dtype=np.float32)
        fsc._pair_product(lib_, a, np.ascontiguousarray(w), lists.rows_in, lists.rows_out, lists.start, out)
        return out

    monkeypatch.setattr(fsc, "_bfloat16_product", float32_product)
    monkeypatch.setattr(fsc, "_BFLOAT16_CHECKED", {})
    assert not fsc._bfloat16_matches(lib, 32, 32)
    features, weight, lists = _conv_inputs(32, 32)
    with caplog.at_level(logging.WARNING, logger=fsc.__name__), bfloat16_products(), torch.no_grad():
        assert fsc._bfloat16_conv(features, weight, lists, 200) is None
        assert fsc._bfloat16_conv(features, weight, lists, 200) is None
    assert sum("disagrees with its reference" in r.getMessage() for r in caplog.records) == 1


def test_without_amx_the_context_changes_nothing(monkeypatch):
    """Where the kernels have no bfloat16 products (another CPU), the float32 kernels run, bit for bit."""
    lib = fsc.load_kernels()
    if lib is None:
        pytest.skip("the fused kernels are not built")

    class NoProducts:
        def __getattr__(self, name):
            return getattr(lib, name)

        @staticmethod
        def cp3d_bfloat16_products():
            return 0

    monkeypatch.setattr(fsc, "load_kernels", lambda: NoProducts())
    assert not bfloat16_products_available()
    features, weight, lists = _conv_inputs(32, 32)
    pairs, counts = _spconv_rulebook(lists, 200)
    plain = fsc.fused_sparse_conv(features, weight, pairs, counts, 200, subm=False)
    with bfloat16_products(), torch.no_grad():
        assert fsc._bfloat16_conv(features, weight, lists, 200) is None
        assert torch.equal(fsc.fused_sparse_conv(features, weight, pairs, counts, 200, subm=False), plain)
