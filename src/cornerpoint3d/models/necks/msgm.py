"""Multi-scale gated module (MSGM) of CornerPoint3D.

As the paper (section "Multi-scale gated module"): parallel convolutions with kernels
1, 3, 5 give ``F_i = Conv_ixi(F_BEV)``; a gate computes per-sample weights
``w = softmax(W2 ReLU(W1 GAP(F_BEV) + b1) + b2)`` over the scales; the output is
``F_out = sum_i w_i F_i``. The weights depend on the whole frame through the global
average pooling, so each frame (sample) gets its own mix of receptive fields.
"""

from __future__ import annotations

from typing import Optional, Tuple

import torch
from torch import nn

from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.config import MSGMConfig


class MSGM(nn.Module):
    """Args:
        in_channels: C of the BEV features.
        cfg: kernel sizes, output channels, gate width.

    Attributes:
        out_channels, stride: channels of the output; its stride relative to the input (1).
    """

    def __init__(self, in_channels: int, cfg: MSGMConfig):
        super().__init__()
        out = cfg.out_channels or in_channels
        self.convs = nn.ModuleList(nn.Conv2d(in_channels, out, k, padding=k // 2) for k in cfg.kernel_sizes)
        hidden = max(in_channels // cfg.gate_reduction, 1)
        self.fc1 = nn.Linear(in_channels, hidden)
        self.fc2 = nn.Linear(hidden, len(cfg.kernel_sizes))
        self.out_channels = out
        self.stride = 1

    def gate_weights(self, bev: torch.Tensor) -> torch.Tensor:
        """``(B, S)`` softmax weights of the S scales for each sample of ``bev`` (B, C, H, W)."""
        pooled = bev.mean(dim=(2, 3))
        return torch.softmax(self.fc2(torch.relu(self.fc1(pooled))), dim=1)

    def forward(self, bev: torch.Tensor, grid: Optional[BEVGrid] = None, return_weights: bool = False
                ) -> torch.Tensor | Tuple[torch.Tensor, torch.Tensor]:
        """Args:
            bev: ``(B, C, H, W)`` BEV features.
            grid: the detector's BEV grid (the neck interface; not used: the module is translation invariant).

        Returns:
            ``(B, C_out, H, W)`` gated multi-scale features (and the ``(B, S)`` weights if asked).
        """
        w = self.gate_weights(bev)
        out: Optional[torch.Tensor] = None
        for i, conv in enumerate(self.convs):
            term = w[:, i, None, None, None] * conv(bev)
            out = term if out is None else out + term
        return (out, w) if return_weights else out
