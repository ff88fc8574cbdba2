"""The spconv import shim: CPU backward works and matches a dense conv3d; CUDA users are untouched."""

from __future__ import annotations

import importlib

import pytest
import torch
import torch.nn.functional as F

from cornerpoint3d.errors import MissingDependencyError
from cornerpoint3d.models import spconv_compat


def _sparse_input(seed: int = 0, shape=(6, 7, 8), n_active: int = 40, channels: int = 3):
    g = torch.Generator().manual_seed(seed)
    d, h, w = shape
    flat = torch.randperm(d * h * w, generator=g)[:n_active]
    zyx = torch.stack([flat // (h * w), (flat // w) % h, flat % w], 1)
    coords = torch.cat([torch.zeros(n_active, 1, dtype=torch.long), zyx], 1).int()
    feats = torch.randn(n_active, channels, generator=g, dtype=torch.float64)
    return coords, feats


def _dense(coords, feats, shape):
    out = torch.zeros((1, feats.shape[1]) + tuple(shape), dtype=feats.dtype)
    c = coords.long()
    out[0, :, c[:, 1], c[:, 2], c[:, 3]] = feats.T
    return out


@pytest.mark.parametrize("kind", ["subm", "strided"])
def test_sparse_conv_gradients_match_dense_conv3d(kind):
    spconv = spconv_compat.import_spconv()
    shape = (6, 7, 8)
    coords, feats = _sparse_input(shape=shape)
    if kind == "subm":
        conv = spconv.SubMConv3d(3, 4, 3, padding=1, bias=False, indice_key="k")
        stride = 1
    else:
        conv = spconv.SparseConv3d(3, 4, 3, stride=2, padding=1, bias=False)
        stride = 2
    conv = conv.double()
    x = feats.clone().requires_grad_(True)
    out = conv(spconv.SparseConvTensor(x, coords, list(shape), 1))
    g_out = torch.randn(out.features.shape, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    (out.features * g_out).sum().backward()

    # dense reference: spconv weights are (out, kz, ky, kx, in)
    w = conv.weight.detach().clone().permute(0, 4, 1, 2, 3).requires_grad_(True)
    xd = _dense(coords, feats, shape).requires_grad_(True)
    yd = F.conv3d(xd, w, stride=stride, padding=1)
    oc = out.indices.long()
    y_at = yd[0, :, oc[:, 1], oc[:, 2], oc[:, 3]].T  # dense output at the sparse output sites
    torch.testing.assert_close(y_at, out.features.detach())
    (y_at * g_out).sum().backward()
    c = coords.long()
    torch.testing.assert_close(x.grad, xd.grad[0, :, c[:, 1], c[:, 2], c[:, 3]].T)
    torch.testing.assert_close(conv.weight.grad.permute(0, 4, 1, 2, 3), w.grad)


@pytest.mark.skipif(torch.cuda.is_available(), reason="the failure only exists without CUDA")
def test_without_the_patch_the_cpu_backward_fails(monkeypatch):
    """spconv's own loop (the fused kernels never reach its stream lookup)."""
    spconv = spconv_compat.import_spconv()
    assert spconv_compat.stock_get_current_stream is not None
    monkeypatch.setattr(importlib.import_module("spconv.pytorch.ops"), "get_current_stream",
                        spconv_compat.stock_get_current_stream)
    coords, feats = _sparse_input()
    x = feats.float().requires_grad_(True)
    conv = spconv.SubMConv3d(3, 4, 3, padding=1, bias=False, indice_key="k")
    with spconv_compat.sparse_conv_backend("spconv"):
        out = conv(spconv.SparseConvTensor(x, coords, [6, 7, 8], 1))  # the forward is fine
        with pytest.raises(AssertionError, match="CUDA"):
            out.features.sum().backward()


def test_patch_only_without_cuda(monkeypatch):
    spconv_compat.import_spconv()
    ops = importlib.import_module("spconv.pytorch.ops")
    if torch.cuda.is_available():
        assert not spconv_compat.cpu_patch_applied()
        assert ops.get_current_stream is not spconv_compat._null_stream
    else:
        assert spconv_compat.cpu_patch_applied()
        assert ops.get_current_stream is spconv_compat._null_stream
    # a CUDA machine (simulated) on a fresh process state gets stock spconv
    monkeypatch.setattr(spconv_compat, "_patched", [])
    original = importlib.import_module("spconv.pytorch.cppcore").get_current_stream
    monkeypatch.setattr(importlib.import_module("spconv.pytorch.hash"), "get_current_stream", original)
    spconv_compat.import_spconv(cuda_available=lambda: True)
    assert importlib.import_module("spconv.pytorch.hash").get_current_stream is original


def test_missing_spconv_names_the_package(monkeypatch):
    real_import = importlib.import_module

    def fake_import(name, *args):
        if name.startswith("spconv"):
            raise ImportError("No module named 'spconv'")
        return real_import(name, *args)

    monkeypatch.setattr(spconv_compat.importlib, "import_module", fake_import)
    with pytest.raises(MissingDependencyError, match="spconv-cu"):
        spconv_compat.import_spconv()


def test_cpu_sparse_conv_is_deterministic_with_several_threads():
    """spconv's CPU scatter-add races with >1 thread; import_spconv serialises it."""
    from cornerpoint3d.models.spconv_compat import import_spconv

    spconv = import_spconv()
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        g = torch.Generator().manual_seed(0)
        coords = torch.unique(torch.randint(0, 40, (8000, 3), generator=g), dim=0).int()
        indices = torch.cat([torch.zeros(len(coords), 1, dtype=torch.int32), coords], 1)
        x = spconv.SparseConvTensor(torch.randn(len(indices), 16, generator=g), indices, [40, 40, 40], 1)
        torch.manual_seed(0)
        convs = [spconv.SubMConv3d(16, 32, 3, indice_key="k"), spconv.SparseConv3d(16, 32, 3, stride=2)]
        for backend in spconv_compat.SPARSE_CONV_BACKENDS:
            for conv in convs:
                with torch.no_grad(), spconv_compat.sparse_conv_backend(backend):
                    outs = [conv(x).features for _ in range(4)]
                for o in outs[1:]:
                    assert torch.equal(o, outs[0]), backend
    finally:
        torch.set_num_threads(threads)
