"""Torch box basics: BEV corners, the nearest corner, angle wrapping (any device, any float dtype).

The conventions are :mod:`cornerpoint3d.geometry.boxes`' (its constants are used, not
redefined): boxes ``(x, y, z, l, w, h, yaw)`` with the centre at ``(x, y, z)``; BEV corners
counter-clockwise FL, RL, RR, FR (local signs ``(+,+), (-,+), (-,-), (+,-)`` times
``(l/2, w/2)``, ``CORNER_SIGNS_BEV``); the nearest corner is the one closest to ``origin``
with ties within ``TIE_TOLERANCE`` going to the lowest index (use float64 for the tie test).
"""

from __future__ import annotations

from typing import Sequence

import torch

from cornerpoint3d.geometry.boxes import CORNER_SIGNS_BEV, TIE_TOLERANCE


def corner_signs(like: torch.Tensor) -> torch.Tensor:
    """``(4, 2)`` local (along, left) half-extent signs of the corners, dtype/device of ``like``."""
    return torch.as_tensor(CORNER_SIGNS_BEV * 2.0, dtype=like.dtype, device=like.device)


def rotate(local: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Rotate local (along, left) vectors ``(..., 2)`` by ``yaw`` (broadcast to ``...``) into the frame."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    return torch.stack([local[..., 0] * c - local[..., 1] * s, local[..., 0] * s + local[..., 1] * c], -1)


def corners_bev(center: torch.Tensor, dims: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """BEV corners ``(N, 4, 2)`` of boxes with centres ``(N, 2)``, ``(l, w)`` ``(N, 2)``, yaw ``(N,)``."""
    local = corner_signs(center)[None] * dims[:, None, :] / 2  # (N, 4, 2)
    return rotate(local, yaw[:, None]) + center[:, None, :]


def nearest_index(corners: torch.Tensor, origin: Sequence[float]) -> torch.Tensor:
    """Index ``(N,)`` of the corner of ``corners`` ``(N, 4, 2)`` nearest to ``origin``; ties -> lowest index."""
    o = torch.as_tensor(origin, dtype=corners.dtype, device=corners.device)
    d = torch.linalg.norm(corners - o, dim=-1)
    near = d <= d.min(dim=1, keepdim=True).values + TIE_TOLERANCE
    # the first True along the corners: argmax of a strictly decreasing score over the True ones
    rank = near.to(torch.int64) * (4 - torch.arange(4, device=corners.device))
    return rank.argmax(dim=1)


def nearest_corner_index(boxes: torch.Tensor, origin: Sequence[float] = (0.0, 0.0)) -> torch.Tensor:
    """``(N,)`` nearest BEV corner index of boxes ``(N, 7)`` (as ``geometry.boxes.nearest_corner_index``)."""
    return nearest_index(corners_bev(boxes[:, :2], boxes[:, 3:5], boxes[:, 6]), origin)


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Angles wrapped into ``[-pi, pi)``."""
    return torch.remainder(a + torch.pi, 2 * torch.pi) - torch.pi


def box_corners_bev(boxes: torch.Tensor) -> torch.Tensor:
    """BEV corners ``(N, 4, 2)`` of boxes ``(N, 7)`` (as ``geometry.boxes.corners_bev``)."""
    return corners_bev(boxes[:, :2], boxes[:, 3:5], boxes[:, 6])


def nearest_corner(boxes: torch.Tensor, origin: Sequence[float] = (0.0, 0.0)) -> torch.Tensor:
    """BEV coordinates ``(N, 2)`` of each box's nearest corner to ``origin`` (as ``geometry.boxes.nearest_corner``)."""
    corners = box_corners_bev(boxes)
    return corners[torch.arange(corners.shape[0], device=boxes.device), nearest_index(corners, origin)]
