"""RoI pooling's loops: the max over gathered rows and the neighbour lookup, against plain torch."""

from __future__ import annotations

import pytest
import torch

from cornerpoint3d.models.ops.gather_max import gather_max
from cornerpoint3d.models.roi_heads.voxel_pool import NEIGHBOUR_OFFSETS, SparseVoxelLookup


def _distinct_rows(n_out: int, per_out: int, n_rows: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.stack([torch.randperm(n_rows, generator=g)[:per_out] for _ in range(n_out)])


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_gather_max_equals_amax_of_the_gathered_rows_and_its_gradient(dtype):
    g = torch.Generator().manual_seed(0)
    x = torch.randn(60, 5, generator=g, dtype=dtype)
    x = torch.cat([x, torch.full((1, 5), float("-inf"), dtype=dtype)]).requires_grad_(True)  # the "no voxel" row
    rows = _distinct_rows(40, 27, 61, seed=1)
    rows[3] = 60  # an output with nothing around it: -inf everywhere
    got, want = gather_max(x, rows), x[rows].amax(dim=1)
    assert torch.equal(got, want)
    weight = torch.randn(40, 5, generator=g, dtype=dtype)
    (g_got,) = torch.autograd.grad(torch.relu(got).mul(weight).sum(), x)
    (g_want,) = torch.autograd.grad(torch.relu(want).mul(weight).sum(), x)
    torch.testing.assert_close(g_got, g_want, rtol=0, atol=1e-12 if dtype == torch.float64 else 1e-6)


def test_gather_max_passes_gradcheck_and_handles_no_output():
    x = torch.randn(30, 3, dtype=torch.float64, requires_grad=True)
    rows = _distinct_rows(12, 6, 30, seed=2)
    assert torch.autograd.gradcheck(lambda t: gather_max(t, rows), (x,))
    empty = gather_max(x, rows[:0])
    assert empty.shape == (0, 3)
    with pytest.raises(ValueError):
        gather_max(x, rows[:, :0])


@pytest.mark.parametrize("ordered", [False, True])
def test_neighbour_rows_equal_finding_each_neighbour_index(ordered):
    """Cells in any order (a binary search each), and in lexicographic order with repeats, as the
    pool's distinct cells come (merged with the voxels' sorted keys)."""
    shape = (4, 9, 11)
    g = torch.Generator().manual_seed(3)
    cells_all = torch.stack(torch.meshgrid(torch.arange(2), *[torch.arange(s) for s in shape], indexing="ij"),
                            -1).reshape(-1, 4)
    voxels = cells_all[torch.randperm(len(cells_all), generator=g)[:250]]
    look = SparseVoxelLookup(voxels.int(), shape)
    # query cells inside, on the border and outside the grid (up to two beyond, as the pool clamps)
    cells = torch.stack([torch.randint(0, 2, (300,), generator=g)]
                        + [torch.randint(-2, s + 2, (300,), generator=g) for s in shape], dim=1)
    if ordered:
        key = (((cells[:, 0] * 8 + cells[:, 1] + 2) * 13 + cells[:, 2] + 2) * 15) + cells[:, 3] + 2
        cells = cells[torch.argsort(key)]
    offsets = NEIGHBOUR_OFFSETS.flip(-1)
    query = torch.cat([cells[:, None, :1].expand(-1, 27, 1), cells[:, None, 1:] + offsets[None]], dim=-1)
    want = look.find(query)
    want = torch.where(want >= 0, want, torch.full_like(want, 999))
    got = look.neighbours(cells, offsets, missing=999)
    assert torch.equal(got, want)
    assert (got != 999).any() and (got == 999).any()
    assert torch.equal(SparseVoxelLookup(voxels[:0].int(), shape).neighbours(cells, offsets, missing=7),
                       torch.full((300, 27), 7, dtype=torch.int64))
