"""The one-pass frozen BatchNorm + residual + ReLU (models/ops/batchnorm_act.py) against torch's operations."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
from torch import nn

from cornerpoint3d.models.backbones.sparse_backbone import VoxelResBackbone8x
from cornerpoint3d.models.config import BackboneConfig
from cornerpoint3d.models.ops import batchnorm_act as bna
from cornerpoint3d.models.ops.fused_sparse_conv import load_kernels
from cornerpoint3d.models.shared_batch import convert_to_shared_batchnorm

pytestmark = pytest.mark.skipif(load_kernels() is None, reason="no C++ compiler for the fused kernels")


def frozen_bn(channels: int, seed: int) -> nn.BatchNorm1d:
    gen = torch.Generator().manual_seed(seed)
    bn = nn.BatchNorm1d(channels, eps=1e-3)
    with torch.no_grad():
        bn.weight.copy_(torch.rand(channels, generator=gen) * 2 + 0.05)
        bn.bias.copy_(torch.randn(channels, generator=gen))
        bn.running_mean.copy_(torch.randn(channels, generator=gen) * 3)
        bn.running_var.copy_(torch.rand(channels, generator=gen) * 9 + 1e-4)
    return bn.eval()


def bits(t: torch.Tensor) -> np.ndarray:
    return t.detach().contiguous().view(torch.int32).numpy()


@pytest.mark.parametrize("channels", [8, 16, 32, 64, 5])
@pytest.mark.parametrize("residual,relu", [(False, True), (True, True), (True, False), (False, False)])
def test_the_pass_gives_torchs_floats_bit_for_bit_in_place(channels, residual, relu):
    bn = frozen_bn(channels, seed=channels)
    gen = torch.Generator().manual_seed(1)
    x = torch.randn(1001, channels, generator=gen) * 4
    x[:5, 0] = torch.tensor([-0.0, 0.0, float("nan"), float("inf"), -float("inf")])
    identity = torch.randn(1001, channels, generator=gen) if residual else None
    with torch.no_grad():
        expected = bn(x)
        if residual:
            expected = expected + identity
        if relu:
            expected = torch.relu(expected)
        features = x.clone()
        out = bna.batchnorm_act(bn, features, identity, relu)
    assert out.data_ptr() == features.data_ptr()  # the one-pass path ran, in place
    assert np.array_equal(bits(out), bits(expected))


def test_a_trainable_or_training_batchnorm_takes_torchs_operations():
    bn = frozen_bn(16, seed=0)
    x = torch.randn(50, 16, requires_grad=True)
    out = bna.batchnorm_act(bn, x)  # autograd on: torch's operations, the input untouched
    assert out.data_ptr() != x.data_ptr() and out.requires_grad
    out.sum().backward()
    assert x.grad is not None
    bn.train()
    with torch.no_grad():
        x2 = torch.randn(50, 16)
        before = x2.clone()
        out = bna.batchnorm_act(bn, x2)
    assert torch.equal(x2, before) and out.data_ptr() != x2.data_ptr()


def test_a_channel_count_where_the_pass_differs_from_torch_takes_torchs_operations(monkeypatch):
    monkeypatch.setitem(bna._MATCHES, 16, False)
    bn = frozen_bn(16, seed=2)
    x = torch.randn(40, 16)
    with torch.no_grad():
        out = bna.batchnorm_act(bn, x)
        assert out.data_ptr() != x.data_ptr()
        assert torch.equal(out, torch.relu(bn(x)))


def test_the_probe_notices_a_pass_that_rounds_otherwise(monkeypatch, caplog):
    """The self-check compares bits: a pass off by one unit in the last place is not used."""
    real = bna._pass

    def off_by_one_ulp(lib, bn, features, residual, relu):
        out = real(lib, bn, features, residual, relu)
        return torch.nextafter(out, torch.full_like(out, float("inf")))

    monkeypatch.setattr(bna, "_pass", off_by_one_ulp)
    monkeypatch.setattr(bna, "_MATCHES", {})
    with caplog.at_level(logging.WARNING, logger=bna.__name__):
        assert not bna._matches_torch(load_kernels(), 8)
    assert "differs from torch's for 8 channels" in caplog.text


def small_backbone(residual: bool) -> VoxelResBackbone8x:
    torch.manual_seed(0)
    cfg = BackboneConfig(channels=(8, 16, 16, 32), blocks_per_stage=(1, 1, 1, 1), out_channels=32, residual=residual,
                         stage4_padding_z=1)
    net = VoxelResBackbone8x(4, (40, 32, 16), cfg)
    for m in net.modules():  # statistics away from the identity, so that the BatchNorms matter
        if isinstance(m, nn.BatchNorm1d):
            with torch.no_grad():
                m.running_mean.normal_()
                m.running_var.uniform_(0.2, 3.0)
                m.weight.uniform_(0.5, 1.5)
                m.bias.normal_()
    return net.eval()


def voxels(seed: int):
    rng = np.random.default_rng(seed)
    coords = np.unique(np.concatenate([np.zeros((600, 1), int), rng.integers(0, [17, 32, 40], (600, 3))], 1), axis=0)
    coords = coords[np.lexsort(coords.T[::-1])]
    return torch.randn(len(coords), 4), torch.from_numpy(coords.astype(np.int32))


@pytest.mark.parametrize("residual", [True, False], ids=["residual blocks", "plain layers"])
@pytest.mark.parametrize("shared", [False, True], ids=["BatchNorm1d", "SharedBatchNorm"])
def test_a_frozen_backbone_without_autograd_gives_the_floats_of_torchs_operations(residual, shared):
    net = small_backbone(residual)
    if shared:
        convert_to_shared_batchnorm(net)
    features, coords = voxels(3)
    with torch.no_grad():
        fast = net(features, coords, 1)
    torch_ops = net(features, coords, 1)  # autograd on: every BatchNorm + ReLU through torch
    for a, b in zip(fast.stages + [fast.out], torch_ops.stages + [torch_ops.out]):
        assert np.array_equal(bits(a.features), bits(b.features))


def test_the_backbone_keeps_its_state_dict_keys():
    keys = set(small_backbone(True).state_dict())
    assert {"conv_input.0.weight", "conv_input.1.running_var", "stage2.0.0.weight", "stage2.0.1.bias",
            "stage1.0.bn2.weight", "conv_out.0.weight", "conv_out.1.running_mean"} <= keys
    assert not any(k.startswith("conv_input.2") for k in keys)
