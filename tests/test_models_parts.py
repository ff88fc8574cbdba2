"""Shapes and gradients of the detector parts: VFE, sparse backbone, height compression, BEV backbone, MSGM."""

from __future__ import annotations

import pytest
import torch

from cornerpoint3d.models.backbones.bev_backbone import BEVBackbone
from cornerpoint3d.models.config import BackboneConfig, BEVBackboneConfig, MSGMConfig
from cornerpoint3d.models.backbones.height_compression import HeightCompression
from cornerpoint3d.models.necks.msgm import MSGM
from cornerpoint3d.models.backbones.sparse_backbone import VoxelResBackbone8x, backbone_output_depth
from cornerpoint3d.models.backbones.vfe import MeanVFE


def test_mean_vfe_ignores_padding():
    voxels = torch.zeros(2, 3, 4)
    voxels[0, :2] = torch.tensor([[1.0, 2, 3, 0.5], [3.0, 4, 5, 0.1]])
    voxels[1, :1] = torch.tensor([[7.0, 8, 9, 1.0]])
    out = MeanVFE(4)(voxels, torch.tensor([2, 1], dtype=torch.int32))
    torch.testing.assert_close(out, torch.tensor([[2.0, 3, 4, 0.3], [7.0, 8, 9, 1.0]]))


def test_backbone_depth_kitti_grid():
    # KITTI grid 40 z voxels -> sparse shape 41 -> 21 -> 11 -> 5 -> 2, as OpenPCDet's VoxelBackBone8x
    # (pcdet/models/backbones_3d/spconv_backbone.py of open-mmlab/OpenPCDet at commit 8caccce)
    assert backbone_output_depth(BackboneConfig(), 40) == 2
    assert backbone_output_depth(BackboneConfig(), 20) == 0
    assert backbone_output_depth(BackboneConfig(stage4_padding_z=1), 20) == 1


def _random_sparse(grid=(64, 48, 20), n=600, batch=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    nx, ny, nz = grid
    coords = []
    for b in range(batch):
        flat = torch.randperm(nx * ny * nz, generator=g)[:n]
        coords.append(torch.stack([torch.full((n,), b), flat // (ny * nx), (flat // nx) % ny, flat % nx], 1))
    return torch.cat(coords).int(), torch.randn(batch * n, 4, generator=g)


@pytest.mark.parametrize("residual", [True, False])
def test_sparse_backbone_stages_shapes_and_gradients(residual):
    cfg = BackboneConfig(channels=(4, 8, 8, 16), blocks_per_stage=(1, 1, 1, 1), out_channels=16,
                         residual=residual, stage4_padding_z=1)
    net = VoxelResBackbone8x(4, (64, 48, 20), cfg)
    coords, feats = _random_sparse()
    feats.requires_grad_(True)
    out = net(feats, coords, 2)
    shapes = [list(s.spatial_shape) for s in out.stages]
    assert shapes == [[21, 48, 64], [11, 24, 32], [6, 12, 16], [3, 6, 8]]
    assert [s.features.shape[1] for s in out.stages] == [4, 8, 8, 16]
    assert list(out.out.spatial_shape) == [1, 6, 8] and net.out_depth == 1
    bev = HeightCompression(16, net.out_depth)(out.out)
    assert bev.shape == (2, 16, 6, 8)
    bev.square().sum().backward()
    assert feats.grad is not None and feats.grad.abs().sum() > 0
    assert all(p.grad is not None for p in net.parameters())


def test_sparse_backbone_stride_4_keeps_xy_resolution_in_stage_4():
    cfg = BackboneConfig(channels=(4, 8, 8, 16), blocks_per_stage=(1, 1, 1, 1), out_channels=16,
                         stage4_padding_z=1, stage4_stride_xy=1)
    assert cfg.stride == 4 and BackboneConfig().stride == 8
    net = VoxelResBackbone8x(4, (64, 48, 20), cfg)
    coords, feats = _random_sparse()
    out = net(feats, coords, 2)
    assert [list(s.spatial_shape) for s in out.stages][3] == [3, 12, 16]
    assert out.strides == (1, 2, 4, 4)
    assert list(out.out.spatial_shape) == [1, 12, 16]
    with pytest.raises(ValueError, match="stage4_stride_xy"):
        BackboneConfig(stage4_stride_xy=3)


def test_sparse_backbone_rejects_too_flat_grids():
    with pytest.raises(ValueError, match="stage4_padding_z"):
        VoxelResBackbone8x(4, (64, 48, 8), BackboneConfig())


def test_height_compression_stacks_z_into_channels():
    spconv = pytest.importorskip("spconv.pytorch")
    feats = torch.arange(6.0).reshape(3, 2)  # 3 voxels, 2 channels
    coords = torch.tensor([[0, 0, 0, 0], [0, 1, 0, 0], [0, 1, 1, 2]], dtype=torch.int32)
    bev = HeightCompression(2, 2)(spconv.SparseConvTensor(feats, coords, [2, 2, 3], 1))
    assert bev.shape == (1, 4, 2, 3)
    # channel c*D + d
    assert bev[0, :, 0, 0].tolist() == [0.0, 2.0, 1.0, 3.0]
    assert bev[0, :, 1, 2].tolist() == [0.0, 4.0, 0.0, 5.0]


def test_bev_backbone_levels_upsample_and_concat():
    cfg = BEVBackboneConfig(layer_nums=[1, 1], layer_strides=[1, 2], num_filters=[8, 16],
                            upsample_strides=[1, 2], num_upsample_filters=[8, 8])
    net = BEVBackbone(12, cfg)
    x = torch.randn(2, 12, 20, 24, requires_grad=True)
    y = net(x)
    assert y.shape == (2, 16, 20, 24) and net.out_channels == 16 and net.downsample == 1
    y.sum().backward()
    assert x.grad.abs().sum() > 0
    up = BEVBackbone(12, BEVBackboneConfig([1], [1], [8], [2], [6]))
    assert up(x).shape == (2, 6, 40, 48) and up.downsample == 0.5


def test_bev_backbone_config_rejects_mismatched_levels():
    with pytest.raises(ValueError, match="different strides"):
        BEVBackboneConfig([1, 1], [1, 2], [8, 8], [1, 1], [8, 8])


def test_msgm_weights_per_sample_sum_to_one_and_differ():
    torch.manual_seed(0)
    m = MSGM(16, MSGMConfig())
    x = torch.randn(3, 16, 10, 12)
    x[1] *= 5.0
    x[2] += 2.0
    out, w = m(x, return_weights=True)
    assert out.shape == (3, 16, 10, 12) and w.shape == (3, 3)
    torch.testing.assert_close(w.sum(dim=1), torch.ones(3))
    assert (w[0] - w[1]).abs().max() > 1e-3 and (w[0] - w[2]).abs().max() > 1e-3
    # the output is the weighted sum of the three convolutions, per sample
    ref = sum(w[:, i, None, None, None] * conv(x) for i, conv in enumerate(m.convs))
    torch.testing.assert_close(out, ref)
    assert [c.kernel_size for c in m.convs] == [(1, 1), (3, 3), (5, 5)]
    out.square().mean().backward()
    assert m.fc1.weight.grad.abs().sum() > 0 and all(c.weight.grad is not None for c in m.convs)


@pytest.mark.parametrize("kernels, out_channels", [((1, 3, 5), None), ((3, 1), 6), ((1, 3, 5, 7), 4)])
def test_msgm_mixed_kernel_training_path_equals_the_sum_of_convolutions(kernels, out_channels):
    """Training runs one convolution with the per-sample mixed kernel; evaluation the separate
    convolutions. Same output and same gradients (weights, gate, input) up to float rounding."""
    torch.manual_seed(2)
    x = torch.randn(3, 8, 9, 11)
    x[1] *= 4.0
    import copy

    first = MSGM(8, MSGMConfig(kernel_sizes=list(kernels), out_channels=out_channels))
    grads = {}
    for training in (False, True):
        m = copy.deepcopy(first).train(training)
        xx = x.clone().requires_grad_(True)
        out, w = m(xx, return_weights=True)
        (out * torch.linspace(-1, 1, out.numel()).reshape(out.shape)).sum().backward()
        grads[training] = (out.detach(), xx.grad, [p.grad for p in m.parameters()])
    (out_eval, gx_eval, gp_eval), (out_train, gx_train, gp_train) = grads[False], grads[True]
    assert out_train.shape == (3, out_channels or 8, 9, 11)
    torch.testing.assert_close(out_train, out_eval, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(gx_train, gx_eval, rtol=1e-4, atol=1e-5)
    for a, b in zip(gp_train, gp_eval):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


def test_msgm_single_sample_is_independent_of_the_batch():
    torch.manual_seed(1)
    m = MSGM(8, MSGMConfig(out_channels=4))
    x = torch.randn(2, 8, 6, 6)
    torch.testing.assert_close(m(x[:1]), m(x)[:1])
