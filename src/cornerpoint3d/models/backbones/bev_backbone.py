"""2D BEV backbone shaped like OpenPCDet's BaseBEVBackbone: strided levels, deconv up, concat."""

from __future__ import annotations

from typing import List

import torch
from torch import nn

from cornerpoint3d.models.backbones.sparse_backbone import conv_out_size
from cornerpoint3d.models.config import BEVBackboneConfig

BN_EPS, BN_MOMENTUM = 1e-3, 0.01


def conv_bn_relu(cin: int, cout: int, stride: int = 1) -> List[nn.Module]:
    """3x3 conv (zero padding 1) + BN + ReLU."""
    return [nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
            nn.BatchNorm2d(cout, eps=BN_EPS, momentum=BN_MOMENTUM), nn.ReLU()]


class BEVBackbone(nn.Module):
    """Multi-level 2D CNN over the BEV map (see :class:`BEVBackboneConfig`).

    Args:
        in_channels: C_in of the BEV map from height compression.
        cfg: levels, strides, filters, upsampling.

    Attributes:
        out_channels: C of the output; stride: the output's stride relative to the input (a
            float: 0.5 when it upsamples); see :meth:`output_size`.
    """

    def __init__(self, in_channels: int, cfg: BEVBackboneConfig):
        super().__init__()
        self.levels = nn.ModuleList()
        self.ups = nn.ModuleList()
        cin = in_channels
        for n, s, f, us, uf in zip(cfg.layer_nums, cfg.layer_strides, cfg.num_filters,
                                   cfg.upsample_strides, cfg.num_upsample_filters):
            layers = conv_bn_relu(cin, f, s)
            for _ in range(n):
                layers += conv_bn_relu(f, f)
            self.levels.append(nn.Sequential(*layers))
            self.ups.append(nn.Sequential(
                nn.ConvTranspose2d(f, uf, us, stride=us, bias=False),
                nn.BatchNorm2d(uf, eps=BN_EPS, momentum=BN_MOMENTUM), nn.ReLU()))
            cin = f
        self.out_channels = cfg.out_channels
        self.downsample = cfg.downsample
        self.stride = cfg.downsample
        self._first = (cfg.layer_strides[0], cfg.upsample_strides[0])

    def output_size(self, height: int, width: int) -> tuple[int, int]:
        """``(H, W)`` of the output for an input map of ``height x width`` (every level ends there)."""
        s0, u0 = self._first
        return conv_out_size(height, 3, s0, 1) * u0, conv_out_size(width, 3, s0, 1) * u0

    def forward(self, bev: torch.Tensor) -> torch.Tensor:
        """Args:
            bev: ``(B, C_in, H, W)``.

        Returns:
            ``(B, sum(num_upsample_filters), H / downsample, W / downsample)``.
        """
        outs = []
        x = bev
        for level, up in zip(self.levels, self.ups):
            x = level(x)
            outs.append(up(x))
        return torch.cat(outs, dim=1) if len(outs) > 1 else outs[0]
