"""CenterPoint's "separate head": a shared conv, then one small conv branch per output group."""

from __future__ import annotations

from typing import Dict, Mapping

import torch
from torch import nn

BN_EPS, BN_MOMENTUM = 1e-5, 0.1  # OpenPCDet's head uses torch's default BatchNorm2d


class SeparateHead(nn.Module):
    """Shared 3x3 conv + BN + ReLU, then per branch ``num_conv - 1`` (3x3 conv + BN + ReLU) and a 3x3 output conv.

    Args:
        in_channels: C of the BEV features.
        head_channels: channels of the shared conv and of the branches' hidden convs.
        branch_channels: output channels of every branch, e.g. ``{"heatmap": 3, "offset": 2, ...}``.
        num_conv: convs per branch, output conv included.
        heatmap_branch: name of the branch whose output bias is ``hm_bias_init`` (logits of the heatmap).
        hm_bias_init: initial heatmap bias (-2.19: a prior probability of about 0.1).
    """

    def __init__(self, in_channels: int, head_channels: int, branch_channels: Mapping[str, int],
                 num_conv: int, heatmap_branch: str = "heatmap", hm_bias_init: float = -2.19):
        super().__init__()
        self.shared = nn.Sequential(
            nn.Conv2d(in_channels, head_channels, 3, padding=1, bias=True),
            nn.BatchNorm2d(head_channels, eps=BN_EPS, momentum=BN_MOMENTUM), nn.ReLU())
        self.branches = nn.ModuleDict()
        for name, cout in branch_channels.items():
            layers = []
            for _ in range(num_conv - 1):
                layers += [nn.Conv2d(head_channels, head_channels, 3, padding=1, bias=False),
                           nn.BatchNorm2d(head_channels, eps=BN_EPS, momentum=BN_MOMENTUM), nn.ReLU()]
            out_conv = nn.Conv2d(head_channels, cout, 3, padding=1, bias=True)
            layers.append(out_conv)
            branch = nn.Sequential(*layers)
            if name == heatmap_branch:
                nn.init.constant_(out_conv.bias, hm_bias_init)
            else:
                for m in branch.modules():
                    if isinstance(m, nn.Conv2d):
                        nn.init.kaiming_normal_(m.weight)
                        if m.bias is not None:
                            nn.init.zeros_(m.bias)
            self.branches[name] = branch

    def forward(self, bev: torch.Tensor) -> Dict[str, torch.Tensor]:
        """``bev`` ``(B, C, H, W)`` -> ``{branch: (B, C_branch, H, W)}``."""
        x = self.shared(bev)
        return {name: branch(x) for name, branch in self.branches.items()}
