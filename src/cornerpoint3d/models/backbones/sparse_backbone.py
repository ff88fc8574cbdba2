"""Sparse 3D backbone shaped like OpenPCDet's VoxelResBackBone8x (stride 8, four stages).

Layout (channels from :class:`~cornerpoint3d.models.config.BackboneConfig`, defaults 16/32/64/128):

- input: SubM 3^3 to ``channels[0]`` + BN + ReLU;
- stage 1: ``blocks[0]`` residual blocks (two SubM 3^3 + BN each), stride 1;
- stages 2-4: SparseConv 3^3 stride 2 (stage 4: x/y stride ``stage4_stride_xy``, 2 as OpenPCDet; padded ``(pz, 1, 1)``, pz = 0 as OpenPCDet)
  + BN + ReLU, then ``blocks[i]`` residual blocks;
- output: SparseConv kernel (3, 1, 1), stride (2, 1, 1), no padding, to ``out_channels``.

Spatial shapes are ``(D, H, W)`` = (z, y, x) voxels; the input grid has one extra z layer
(``nz + 1``) as in OpenPCDet, so a KITTI grid [41, 1600, 1408] ends at [2, 200, 176].
The per-stage sparse tensors are kept in :class:`SparseFeatures` for a later RoI stage.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Tuple

import torch
from torch import nn

from cornerpoint3d.models.config import BackboneConfig
from cornerpoint3d.models.ops.batchnorm_act import batchnorm_act
from cornerpoint3d.models.spconv_compat import import_spconv

spconv = import_spconv()


@dataclass
class SparseFeatures:
    """Output of the sparse backbone.

    Attributes:
        stages: the four stages' ``SparseConvTensor`` outputs (strides 1, 2, 4 and 8, or 4 with ``stage4_stride_xy: 1``, in voxels).
        strides: ``(4,)`` voxel strides of ``stages`` in x/y.
        out: the final sparse tensor (stride 8 in x/y) fed to height compression.
    """

    stages: List["spconv.SparseConvTensor"]
    strides: Tuple[int, int, int, int]
    out: "spconv.SparseConvTensor"


def conv_out_size(size: int, kernel: int, stride: int, padding: int) -> int:
    """Output length of a (sparse) convolution along one axis."""
    return (size + 2 * padding - kernel) // stride + 1


def backbone_output_depth(cfg: BackboneConfig, nz: int) -> int:
    """z depth of the backbone output for a grid with ``nz`` voxels in z (input depth nz + 1)."""
    d = nz + 1
    d = conv_out_size(d, 3, 2, 1)
    d = conv_out_size(d, 3, 2, 1)
    d = conv_out_size(d, 3, 2, cfg.stage4_padding_z)
    return conv_out_size(d, 3, 2, 0)


def backbone_output_shape(cfg: BackboneConfig, grid_size: Tuple[int, int, int]) -> Tuple[int, int, int]:
    """``(D, H, W)`` of the backbone output for a grid of ``(nx, ny, nz)`` voxels."""
    nx, ny, nz = grid_size
    w, h = nx, ny
    for s in (2, 2, cfg.stage4_stride_xy):  # stages 2-4: kernel 3, padding 1 in x and y
        w, h = conv_out_size(w, 3, s, 1), conv_out_size(h, 3, s, 1)
    return backbone_output_depth(cfg, nz), h, w  # the output conv's (3, 1, 1) kernel keeps x and y


def _bn(channels: int, cfg: BackboneConfig) -> nn.BatchNorm1d:
    return nn.BatchNorm1d(channels, eps=cfg.bn_eps, momentum=cfg.bn_momentum)


class SparseBasicBlock(spconv.SparseModule):
    """Residual block: SubM 3^3 + BN + ReLU, SubM 3^3 + BN, add the input, ReLU (each BN + ReLU
    through :func:`batchnorm_act`)."""

    def __init__(self, channels: int, cfg: BackboneConfig, indice_key: str):
        super().__init__()
        self.conv1 = spconv.SubMConv3d(channels, channels, 3, padding=1, bias=False, indice_key=indice_key)
        self.bn1 = _bn(channels, cfg)
        self.conv2 = spconv.SubMConv3d(channels, channels, 3, padding=1, bias=False, indice_key=indice_key)
        self.bn2 = _bn(channels, cfg)

    def forward(self, x: "spconv.SparseConvTensor") -> "spconv.SparseConvTensor":
        identity = x.features
        out = self.conv1(x)
        out = out.replace_feature(batchnorm_act(self.bn1, out.features))
        out = self.conv2(out)
        return out.replace_feature(batchnorm_act(self.bn2, out.features, residual=identity))


class SparseConvBNReLU(spconv.SparseSequential):
    """A sparse convolution, BN and ReLU (the BN + ReLU through :func:`batchnorm_act`); the state
    dict of ``SparseSequential(conv, bn, ReLU)``: ``0.weight``, ``1.running_mean``, ..."""

    def __init__(self, conv: nn.Module, bn: nn.Module):
        super().__init__(conv, bn)

    def forward(self, x: "spconv.SparseConvTensor") -> "spconv.SparseConvTensor":
        out = self[0](x)
        return out.replace_feature(batchnorm_act(self[1], out.features))


def _subm_layer(cin: int, cout: int, cfg: BackboneConfig, key: str) -> SparseConvBNReLU:
    return SparseConvBNReLU(spconv.SubMConv3d(cin, cout, 3, padding=1, bias=False, indice_key=key), _bn(cout, cfg))


def _down_layer(cin: int, cout: int, cfg: BackboneConfig, padding, key: str, stride=2) -> SparseConvBNReLU:
    return SparseConvBNReLU(
        spconv.SparseConv3d(cin, cout, 3, stride=stride, padding=padding, bias=False, indice_key=key), _bn(cout, cfg))


def _blocks(n: int, channels: int, cfg: BackboneConfig, key: str) -> List[nn.Module]:
    if cfg.residual:
        return [SparseBasicBlock(channels, cfg, key) for _ in range(n)]
    return [_subm_layer(channels, channels, cfg, key) for _ in range(n)]


class VoxelResBackbone8x(nn.Module):
    """Four-stage sparse 3D CNN with x/y stride 8 (see the module doc).

    Args:
        in_channels: voxel feature channels (from the VFE).
        grid_size: ``(nx, ny, nz)`` voxels of the grid.
        cfg: channels, blocks, residual or plain, BN settings.

    Attributes:
        out_channels: C of the output; out_shape: its ``(D, H, W)``; out_depth: D;
        stride: its x/y stride in voxels (8, or 4 with ``stage4_stride_xy: 1``);
        stage_strides: the four stages' x/y strides; stage_strides_zyx: their ``(z, y, x)`` strides;
        stage_channels: their channels.
    """

    def __init__(self, in_channels: int, grid_size: Tuple[int, int, int], cfg: BackboneConfig):
        super().__init__()
        nx, ny, nz = grid_size
        self.sparse_shape = [nz + 1, ny, nx]
        self.out_shape = backbone_output_shape(cfg, grid_size)
        self.out_depth = self.out_shape[0]
        if self.out_depth < 1:
            raise ValueError(
                f"the grid has only {nz} voxels in z: the sparse backbone's output would be empty; "
                "use a finer z voxel, a taller point range, or backbone_3d.stage4_padding_z: 1"
            )
        c1, c2, c3, c4 = cfg.channels
        b1, b2, b3, b4 = cfg.blocks_per_stage
        self.conv_input = _subm_layer(in_channels, c1, cfg, "subm1")
        self.stage1 = spconv.SparseSequential(*_blocks(b1, c1, cfg, "subm1"))
        self.stage2 = spconv.SparseSequential(_down_layer(c1, c2, cfg, 1, "spconv2"), *_blocks(b2, c2, cfg, "subm2"))
        self.stage3 = spconv.SparseSequential(_down_layer(c2, c3, cfg, 1, "spconv3"), *_blocks(b3, c3, cfg, "subm3"))
        self.stage4 = spconv.SparseSequential(
            _down_layer(c3, c4, cfg, (cfg.stage4_padding_z, 1, 1), "spconv4",
                        stride=(2, cfg.stage4_stride_xy, cfg.stage4_stride_xy)),
            *_blocks(b4, c4, cfg, "subm4")
        )
        self.conv_out = SparseConvBNReLU(
            spconv.SparseConv3d(c4, cfg.out_channels, (3, 1, 1), stride=(2, 1, 1), padding=0, bias=False,
                                indice_key="spconv_down2"),
            _bn(cfg.out_channels, cfg),
        )
        self.out_channels = cfg.out_channels
        self.stride = cfg.stride
        self.stage_strides = (1, 2, 4, cfg.stride)
        # (z, y, x) strides of the four stages: every down-sampling halves z
        self.stage_strides_zyx = ((1, 1, 1), (2, 2, 2), (4, 4, 4), (8, cfg.stride, cfg.stride))
        self.stage_channels = (c1, c2, c3, c4)

    def forward(self, voxel_features: torch.Tensor, coords: torch.Tensor, batch_size: int) -> SparseFeatures:
        """Args:
            voxel_features: ``(V, C_in)`` per-voxel features.
            coords: ``(V, 4)`` int ``(batch, z, y, x)`` voxel indices.
            batch_size: number of frames.
        """
        x = spconv.SparseConvTensor(voxel_features, coords.int(), self.sparse_shape, batch_size)
        x1 = self.stage1(self.conv_input(x))
        x2 = self.stage2(x1)
        x3 = self.stage3(x2)
        x4 = self.stage4(x3)
        return SparseFeatures(stages=[x1, x2, x3, x4], strides=self.stage_strides, out=self.conv_out(x4))
