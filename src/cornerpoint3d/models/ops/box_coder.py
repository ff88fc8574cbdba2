"""SECOND / OpenPCDet's residual box coder: boxes as offsets from anchors (any device).

For a box ``(x, y, z, l, w, h, yaw)`` and its anchor ``(xa, ya, za, la, wa, ha, ra)``, with the
anchor's BEV diagonal ``d = sqrt(la^2 + wa^2)``::

    (x - xa) / d, (y - ya) / d, (z - za) / ha, log(l / la), log(w / wa), log(h / ha),
    yaw - ra                                    (code size 7), or with ``sincos``:
    cos(yaw) - cos(ra), sin(yaw) - sin(ra)      (code size 8).

Both in the LiDAR frame, centres at the box centre (``geometry.boxes``). ``decode(encode(b))``
is ``b`` up to rounding (the yaw up to a multiple of 2 pi without ``sincos``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

#: Sizes are clamped at this before the log (metres), as OpenPCDet does.
MIN_SIZE = 1e-5


@dataclass(frozen=True)
class ResidualCoder:
    """Encode boxes against anchors and back.

    Attributes:
        sincos: code the heading as ``(cos difference, sin difference)`` instead of one angle.
    """

    sincos: bool = False

    @property
    def code_size(self) -> int:
        """Channels of one code: 7, or 8 with ``sincos``."""
        return 8 if self.sincos else 7

    def encode(self, boxes: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
        """Codes ``(N, code_size)`` of boxes ``(N, 7)`` against their anchors ``(N, 7)``."""
        a_size = anchors[:, 3:6].clamp(min=MIN_SIZE)
        b_size = boxes[:, 3:6].clamp(min=MIN_SIZE)
        diagonal = torch.sqrt(a_size[:, 0] ** 2 + a_size[:, 1] ** 2)
        dxy = (boxes[:, :2] - anchors[:, :2]) / diagonal[:, None]
        dz = (boxes[:, 2] - anchors[:, 2]) / a_size[:, 2]
        dsize = torch.log(b_size / a_size)
        if self.sincos:
            dyaw = torch.stack([torch.cos(boxes[:, 6]) - torch.cos(anchors[:, 6]),
                                torch.sin(boxes[:, 6]) - torch.sin(anchors[:, 6])], dim=1)
        else:
            dyaw = (boxes[:, 6] - anchors[:, 6])[:, None]
        return torch.cat([dxy, dz[:, None], dsize, dyaw], dim=1)

    def decode(self, codes: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
        """Boxes ``(N, 7)`` from codes ``(N, code_size)`` and their anchors ``(N, 7)``."""
        a_size = anchors[:, 3:6].clamp(min=MIN_SIZE)
        diagonal = torch.sqrt(a_size[:, 0] ** 2 + a_size[:, 1] ** 2)
        xy = codes[:, :2] * diagonal[:, None] + anchors[:, :2]
        z = codes[:, 2] * a_size[:, 2] + anchors[:, 2]
        size = torch.exp(codes[:, 3:6]) * a_size
        if self.sincos:
            yaw = torch.atan2(torch.sin(anchors[:, 6]) + codes[:, 7], torch.cos(anchors[:, 6]) + codes[:, 6])
        else:
            yaw = codes[:, 6] + anchors[:, 6]
        return torch.cat([xy, z[:, None], size, yaw[:, None]], dim=1)
