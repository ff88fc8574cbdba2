"""EdgeHead's regression codes: RoI -> ground truth as ``(t_x, t_y, t_yaw)``, and back.

The target ``closest_vertex`` (the EdgeHead paper; the authors' ``roi_head_template_corner_102``):

- ``v_g``: the ground-truth box's BEV corner nearest to ``origin`` (the sensor);
- ``v_r``: the nearest corner of the RoI turned to the ground truth's yaw (centre and size kept).
  The two nearest corners are chosen independently, as in the released code, so they may be
  different physical corners;
- ``delta = v_g - v_r``, written in the RoI frame (rotated by ``-yaw_roi``) and divided by the
  RoI's BEV diagonal ``sqrt(l^2 + w^2)``: ``(t_x, t_y)``;
- ``t_yaw = yaw_gt - yaw_roi`` folded by +-pi into ``[-pi/2, pi/2]``.

The control group ``centre`` uses ``delta = c_g - c_r`` (centre residuals), the rest alike.

Decoding moves the RoI by ``delta`` and turns it to ``yaw_roi + t_yaw``; z, l, w and h stay the
RoI's (the first stage's). When the codes are exact, the decoded box (RoI size, ground-truth yaw
up to pi) has its nearest corner on ``v_g`` (``closest_vertex``) or its centre on ``c_g``
(``centre``). A pi flip of the yaw changes neither the corners nor any metric.
"""

from __future__ import annotations

from typing import Sequence

import torch

from cornerpoint3d.models.ops.corners import nearest_corner, rotate, wrap_angle

#: ``(t_x, t_y, t_yaw)``
CODE_SIZE = 3


def fold_half_turn(angle: torch.Tensor) -> torch.Tensor:
    """``angle`` moved by a multiple of pi into ``[-pi/2, pi/2]``."""
    a = wrap_angle(angle)
    a = torch.where(a > torch.pi / 2, a - torch.pi, a)
    return torch.where(a < -torch.pi / 2, a + torch.pi, a)


def bev_diagonal(boxes: torch.Tensor) -> torch.Tensor:
    """``(N,)`` BEV diagonals ``sqrt(l^2 + w^2)`` of boxes ``(N, 7)``."""
    return torch.sqrt(boxes[:, 3] ** 2 + boxes[:, 4] ** 2).clamp(min=1e-6)


def encode_edge_targets(rois: torch.Tensor, gt: torch.Tensor, target: str = "closest_vertex",
                        origin: Sequence[float] = (0.0, 0.0)) -> torch.Tensor:
    """Codes ``(N, 3)`` that move each RoI ``(N, 7)`` onto its ground-truth box ``(N, 7)`` (module doc)."""
    if target == "closest_vertex":
        turned = torch.cat([rois[:, :6], gt[:, 6:7]], dim=1)
        delta = nearest_corner(gt, origin) - nearest_corner(turned, origin)
    elif target == "centre":
        delta = gt[:, :2] - rois[:, :2]
    else:
        raise ValueError(f"unknown EdgeHead target {target!r} (closest_vertex or centre)")
    local = rotate(delta, -rois[:, 6]) / bev_diagonal(rois)[:, None]
    return torch.cat([local, fold_half_turn(gt[:, 6] - rois[:, 6])[:, None]], dim=1)


def decode_edge_boxes(rois: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
    """Boxes ``(N, 7)``: each RoI ``(N, 7)`` moved and turned by its codes ``(N, 3)`` (module doc)."""
    shift = rotate(codes[:, :2] * bev_diagonal(rois)[:, None], rois[:, 6])
    boxes = rois.clone()
    boxes[:, :2] = rois[:, :2] + shift
    boxes[:, 6] = rois[:, 6] + codes[:, 2]
    return boxes
