"""Multi-scale gated module (MSGM) of CornerPoint3D.

As the paper (section "Multi-scale gated module"): parallel convolutions with kernels
1, 3, 5 give ``F_i = Conv_ixi(F_BEV)``; a gate computes per-sample weights
``w = softmax(W2 ReLU(W1 GAP(F_BEV) + b1) + b2)`` over the scales; the output is
``F_out = sum_i w_i F_i``. The weights depend on the whole frame through the global
average pooling, so each frame (sample) gets its own mix of receptive fields.

Convolution is linear, so ``sum_i w_i Conv_k_i(F) = Conv(F; sum_i w_i pad(K_i))``: one
convolution with the largest kernel and a per-sample kernel mixed from the three (centred,
zero-padded). Training uses that form (one 5x5 convolution in place of 1x1 + 3x3 + 5x5: 25
against 35 multiply-adds per output, and one backward instead of three: 252 -> 175 ms per
64 x 80 x 80 sample here); evaluation keeps the three convolutions, so the shipped models'
detections stay bit-identical. The two agree to float rounding (tested, values and gradients).
"""

from __future__ import annotations

from typing import Optional, Tuple

import torch
import torch.nn.functional as F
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
        out = self._mixed_kernel_conv(bev, w) if self.training else self._sum_of_convs(bev, w)
        return (out, w) if return_weights else out

    def _sum_of_convs(self, bev: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        out: Optional[torch.Tensor] = None
        for i, conv in enumerate(self.convs):
            term = w[:, i, None, None, None] * conv(bev)
            out = term if out is None else out + term
        assert out is not None
        return out

    def _mixed_kernel_conv(self, bev: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        """The same sum as one grouped convolution: sample b's kernel is ``sum_i w[b, i] pad(K_i)``."""
        k = max(conv.kernel_size[0] for conv in self.convs)
        b, c, h, wd = bev.shape
        padded = torch.stack([F.pad(conv.weight, [(k - conv.kernel_size[0]) // 2] * 4) for conv in self.convs])
        kernels = torch.einsum("bs,soikl->boikl", w, padded).reshape(b * self.out_channels, c, k, k)
        biases = (w @ torch.stack([conv.bias for conv in self.convs])).reshape(-1)
        out = F.conv2d(bev.reshape(1, b * c, h, wd), kernels, biases, padding=k // 2, groups=b)
        return out.reshape(b, self.out_channels, h, wd)
