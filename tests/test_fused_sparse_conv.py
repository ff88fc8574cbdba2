"""The fused CPU sparse convolution (models/ops/fused_sparse_conv.py) against spconv's own path."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch

from cornerpoint3d.models.spconv_compat import import_spconv, sparse_conv_backend

spconv = import_spconv()
fsc = pytest.importorskip("cornerpoint3d.models.ops.fused_sparse_conv")

pytestmark = pytest.mark.skipif(fsc.load_kernels() is None, reason="no C++ compiler for the fused kernels")

SHAPE = [9, 24, 20]  # (z, y, x)


def random_voxels(seed: int, n_per_frame: int = 300, batch: int = 2, raster: bool = False) -> torch.Tensor:
    """``(N, 4)`` unique int32 ``(b, z, y, x)``, clustered (as LiDAR voxels are), in random order
    or (``raster``) sorted by ``(b, z, y, x)`` as the collate function delivers them."""
    rng = np.random.default_rng(seed)
    rows = []
    for b in range(batch):
        centres = rng.integers([0, 0, 0], SHAPE, size=(6, 3))
        pts = centres[rng.integers(0, 6, 4 * n_per_frame)] + rng.integers(-3, 4, size=(4 * n_per_frame, 3))
        pts = np.clip(pts, 0, np.array(SHAPE) - 1)
        pts = np.unique(pts, axis=0)[:n_per_frame]
        rows.append(np.concatenate([np.full((len(pts), 1), b), pts], axis=1))
    idx = np.concatenate(rows)
    if raster:
        return torch.from_numpy(idx[np.lexsort(idx.T[::-1])].astype(np.int32))
    return torch.from_numpy(idx[rng.permutation(len(idx))].astype(np.int32))


CONVS = {
    "subm 3": dict(subm=True, kernel=3, stride=1, padding=1),
    "down 3 s2": dict(subm=False, kernel=3, stride=2, padding=1),
    "down pz0": dict(subm=False, kernel=3, stride=(2, 2, 2), padding=(0, 1, 1)),
    "z-only (3,1,1) s(2,1,1)": dict(subm=False, kernel=(3, 1, 1), stride=(2, 1, 1), padding=0),
    "stride 1 non-subm": dict(subm=False, kernel=3, stride=1, padding=1),
    "dilated subm": dict(subm=True, kernel=3, stride=1, padding=2, dilation=2),
    "subm, padding 0 (spconv centres it anyway)": dict(subm=True, kernel=3, stride=1, padding=0),
}


def make_conv(spec: dict, c_in: int, c_out: int, seed: int = 0):
    torch.manual_seed(seed)
    kw = dict(bias=False, dilation=spec.get("dilation", 1))
    if spec["subm"]:
        return spconv.SubMConv3d(c_in, c_out, spec["kernel"], padding=spec["padding"], **kw)
    return spconv.SparseConv3d(c_in, c_out, spec["kernel"], stride=spec["stride"], padding=spec["padding"], **kw)


def coordinate_probe(indices: torch.Tensor, channels: int) -> torch.Tensor:
    """A fixed ``(N, C)`` weighting that depends on each row's coordinates, not on its row number,
    so a loss over it does not depend on how a convolution numbers its outputs."""
    code = (indices.double() * torch.tensor([7919.0, 104.0, 11.0, 1.0], dtype=torch.float64)).sum(1, keepdim=True)
    return torch.sin(code + 0.37 * torch.arange(channels, dtype=torch.float64)).float()


def run(conv, indices: torch.Tensor, features: torch.Tensor, backend: str):
    """Output coordinates, features, and the gradients of a fixed loss wrt features and weight."""
    x_feat = features.clone().requires_grad_(True)
    conv.zero_grad(set_to_none=True)
    with sparse_conv_backend(backend):
        out = conv(spconv.SparseConvTensor(x_feat, indices, SHAPE, 2))
        (out.features * coordinate_probe(out.indices, out.features.shape[1])).sum().backward()
    return out.indices, out.features.detach(), x_feat.grad, conv.weight.grad


def by_coordinate(indices: torch.Tensor, rows: torch.Tensor) -> dict:
    return {tuple(c): r for c, r in zip(indices.tolist(), rows.tolist())}


@pytest.mark.parametrize("raster", [False, True], ids=["random order", "raster order"])
@pytest.mark.parametrize("name", list(CONVS))
def test_rulebook_has_spconvs_pairs(name, raster):
    spec = CONVS[name]
    conv = make_conv(spec, 4, 4)
    idx = random_voxels(1, raster=raster)
    ks, st, pd, dl = (conv.kernel_size, conv.stride, conv.padding, conv.dilation)
    import spconv.pytorch.ops as spconv_ops

    stock = spconv_ops.get_indice_pairs.stock
    ref_out, ref_pairs, ref_num = stock(idx, 2, SHAPE, spconv.ConvAlgo.Native, ks, st, pd, dl, [0, 0, 0],
                                        spec["subm"], False)
    out, pairs, num = fsc.rulebook(idx, 2, SHAPE, ks, st, pd, dl, spec["subm"])
    assert sorted(map(tuple, out.tolist())) == sorted(map(tuple, ref_out.tolist()))
    ref_counts = fsc._valid_counts(ref_num.numpy(), spec["subm"])
    centre = pairs.shape[1] // 2
    for k in range(pairs.shape[1]):
        if spec["subm"] and k == centre:
            continue  # spconv runs the centre as a plain product; its pairs are not used
        ours = {(int(i), tuple(out[o].tolist())) for i, o in zip(*pairs[:, k, :int(num[k])].tolist())}
        theirs = {(int(i), tuple(ref_out[o].tolist())) for i, o in zip(*ref_pairs[:, k, :ref_counts[k]].tolist())}
        assert ours == theirs, f"offset {k}"


@pytest.mark.parametrize("name", list(CONVS))
@pytest.mark.parametrize("c_in,c_out,raster", [(4, 8, False), (8, 8, True), (16, 32, False), (32, 32, True),
                                               (3, 5, False)])
def test_fused_convolution_equals_spconv(name, c_in, c_out, raster, monkeypatch):
    monkeypatch.setattr(fsc, "MAX_FUSED_PRODUCT", 10**6)  # the fused path for every width here
    conv = make_conv(CONVS[name], c_in, c_out)
    idx = random_voxels(2, raster=raster)
    feats = torch.randn(idx.shape[0], c_in, generator=torch.Generator().manual_seed(3))
    ref_i, ref_f, ref_gx, ref_gw = run(conv, idx, feats, "spconv")
    got_i, got_f, got_gx, got_gw = run(conv, idx, feats, "fused")
    # rows may be numbered differently: compare by output coordinate
    ref_rows, got_rows = by_coordinate(ref_i, torch.arange(len(ref_i))), by_coordinate(got_i, torch.arange(len(got_i)))
    assert ref_rows.keys() == got_rows.keys()
    order = torch.tensor([got_rows[c] for c in ref_rows])
    torch.testing.assert_close(got_f[order], ref_f, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(got_gx, ref_gx, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(got_gw, ref_gw, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("name", ["subm 3", "down 3 s2"])
def test_gradients_match_a_dense_reference(name):
    """float32 kernels against autograd over a float64 dense-gather formulation of the same rulebook."""
    spec = CONVS[name]
    conv = make_conv(spec, 8, 16)
    idx = random_voxels(4)
    feats = torch.randn(idx.shape[0], 8, generator=torch.Generator().manual_seed(5))
    out_idx, out_f, gx, gw = run(conv, idx, feats, "fused")
    _, pairs, num = fsc.rulebook(idx, 2, SHAPE, conv.kernel_size, conv.stride, conv.padding, conv.dilation,
                                 spec["subm"])
    lists = fsc.build_pair_lists(pairs, num, idx.shape[0], spec["subm"], out_idx.shape[0])
    x = feats.double().requires_grad_(True)
    w = conv.weight.detach().double().requires_grad_(True)
    w_kio = w.reshape(w.shape[0], -1, w.shape[-1]).permute(1, 2, 0)
    y = torch.zeros(out_idx.shape[0], w.shape[0], dtype=torch.float64)
    for k in range(lists.kernel_volume):
        sl = slice(lists.start[k], lists.start[k + 1])
        rows_in = torch.from_numpy(lists.rows_in[sl]).long()
        rows_out = torch.from_numpy(lists.rows_out[sl]).long()
        y = y.index_add(0, rows_out, x[rows_in] @ w_kio[k])
    (y * coordinate_probe(out_idx, y.shape[1]).double()).sum().backward()
    torch.testing.assert_close(out_f.double(), y.detach(), rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(gx.double(), x.grad, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(gw.double(), w.grad, rtol=1e-4, atol=1e-4)


def test_fused_results_are_bit_identical_across_runs_and_thread_counts():
    conv = make_conv(CONVS["subm 3"], 8, 8)
    idx = random_voxels(6)
    feats = torch.randn(idx.shape[0], 8, generator=torch.Generator().manual_seed(7))
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        a = run(conv, idx, feats, "fused")
        b = run(conv, idx, feats, "fused")
        torch.set_num_threads(2)
        c = run(conv, idx, feats, "fused")
    finally:
        torch.set_num_threads(threads)
    for u, v, w in zip(a, b, c):
        assert torch.equal(u, v) and torch.equal(u, w)


def test_the_environment_variable_selects_spconvs_loop(monkeypatch):
    calls = []
    monkeypatch.setattr(fsc, "fused_sparse_conv", lambda *a: calls.append(a))
    conv = make_conv(CONVS["subm 3"], 4, 4)
    idx = random_voxels(8)
    with sparse_conv_backend("spconv"):
        conv(spconv.SparseConvTensor(torch.randn(idx.shape[0], 4), idx, SHAPE, 2))
    assert not calls
    with pytest.raises(ValueError, match="CORNERPOINT3D_SPARSE_CONV"):
        with sparse_conv_backend("mkl"):
            pass


def test_without_a_compiler_spconvs_loop_runs_with_one_warning(monkeypatch, tmp_path, caplog):
    monkeypatch.setenv("CXX", str(tmp_path / "no-such-compiler"))
    monkeypatch.setenv("CORNERPOINT3D_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(fsc, "_lib", {})
    with caplog.at_level(logging.WARNING):
        assert fsc.load_kernels() is None
        assert fsc.load_kernels() is None
    assert sum("spconv's loop runs instead" in r.getMessage() for r in caplog.records) == 1
    conv = make_conv(CONVS["down 3 s2"], 4, 8)
    idx = random_voxels(9)
    feats = torch.randn(idx.shape[0], 4)
    with sparse_conv_backend("fused"):
        got = conv(spconv.SparseConvTensor(feats, idx, SHAPE, 2)).features
    with sparse_conv_backend("spconv"):
        ref = conv(spconv.SparseConvTensor(feats, idx, SHAPE, 2)).features
    assert torch.equal(got, ref)


def test_the_kernels_build_into_a_fresh_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("CORNERPOINT3D_CACHE", str(tmp_path))
    monkeypatch.setattr(fsc, "_lib", {})
    assert fsc.load_kernels() is not None
    built = list((tmp_path / "kernels").glob("sparse_conv_kernels-*.so"))
    assert len(built) == 1
    assert not [p for p in (tmp_path / "kernels").iterdir() if p.is_dir()]  # no temporary folder left


def test_pair_lists_are_built_once_per_rulebook():
    idx = random_voxels(10)
    out, pairs, num = fsc.rulebook(idx, 2, SHAPE, [3, 3, 3], [1, 1, 1], [1, 1, 1], [1, 1, 1], True)
    a = fsc.pair_lists(pairs, num, idx.shape[0], True, idx.shape[0])
    assert fsc.pair_lists(pairs, num, idx.shape[0], True, idx.shape[0]) is a
    ident = id(pairs)
    del pairs
    assert ident not in fsc._LISTS


def test_a_rulebook_naming_rows_outside_the_tensors_is_refused():
    idx = random_voxels(11)
    _, pairs, num = fsc.rulebook(idx, 2, SHAPE, [3, 3, 3], [2, 2, 2], [1, 1, 1], [1, 1, 1], False)
    bad = num.clone()
    pairs[:, 0, int(num[0])] = -1  # spconv's filler past the counts (ours leaves it unwritten)
    bad[0] += 1  # one pair more than it holds: the next entry is -1
    with pytest.raises(ValueError, match="invalid rulebook at kernel offset 0"):
        fsc.build_pair_lists(pairs, bad, idx.shape[0], False, 10**6)
    with pytest.raises(ValueError, match="outside"):
        fsc.build_pair_lists(pairs, num, idx.shape[0], False, 3)  # outputs past row 3


def test_strided_outputs_come_in_raster_order():
    idx = random_voxels(12)
    out, _, _ = fsc.rulebook(idx, 2, SHAPE, [3, 3, 3], [2, 2, 2], [1, 1, 1], [1, 1, 1], False)
    key = ((out[:, 0].long() * 100 + out[:, 1]) * 100 + out[:, 2]) * 100 + out[:, 3]
    assert bool((key[1:] > key[:-1]).all())
