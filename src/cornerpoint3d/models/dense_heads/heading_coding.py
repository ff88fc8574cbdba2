"""How the heatmap heads regress the heading (``HeatmapHeadConfig.heading_coding``).

- ``cos_sin`` (CenterPoint's coding, the default): the code is ``(cos t, sin t)``, decoded by
  ``atan2``: the full turn is regressed, and a car whose front and back look alike gets a
  short, uncertain vector between the two answers.
- ``pi_periodic``: the code is ``(cos 2t, sin 2t)``, the same for ``t`` and ``t + pi``, decoded
  to ``atan2(sin 2t, cos 2t) / 2`` in ``(-pi/2, pi/2]``; a 2-logit front/back classifier then
  picks ``t`` or ``t + pi``: SECOND's direction classifier with 2 bins, offset pi/4 and limit
  offset 0 (OpenPCDet's ``DIR_OFFSET`` / ``DIR_LIMIT_OFFSET``, ``get_direction_target`` and the
  ``dir_cls_preds`` decoding in ``pcdet/models/dense_heads/anchor_head_template.py`` at commit
  32567b0), reusing :mod:`cornerpoint3d.models.dense_heads.direction`. The box itself (its BEV
  rectangle) does not depend on the classifier; only the heading's sign does.

Headings in radians, LiDAR frame (``geometry.boxes``). All torch ops, differentiable, in the
dtype of the inputs.
"""

from __future__ import annotations

from typing import Literal, Optional

import torch

from cornerpoint3d.models.dense_heads.direction import apply_direction, direction_targets

HeadingCoding = Literal["cos_sin", "pi_periodic"]
HEADING_CODINGS = ("cos_sin", "pi_periodic")
#: the front/back classifier's bins (OpenPCDet's SECOND: NUM_DIR_BINS 2, DIR_OFFSET 0.78539, DIR_LIMIT_OFFSET 0)
NUM_DIR_BINS = 2
DIR_OFFSET = 0.78539
DIR_LIMIT_OFFSET = 0.0


def _check(coding: str) -> None:
    if coding not in HEADING_CODINGS:
        raise ValueError(f"heading_coding must be one of {HEADING_CODINGS}, got {coding!r}")


def encode_heading(yaw: torch.Tensor, coding: str) -> torch.Tensor:
    """``(N, 2)`` heading codes of headings ``yaw`` ``(N,)``."""
    _check(coding)
    angle = 2 * yaw if coding == "pi_periodic" else yaw
    return torch.stack([torch.cos(angle), torch.sin(angle)], dim=1)


def decode_heading(rot: torch.Tensor, coding: str) -> torch.Tensor:
    """``(N,)`` headings of heading codes ``rot`` ``(N, 2)`` (cos, sin); ``pi_periodic`` gives the
    heading modulo pi, in ``(-pi/2, pi/2]`` (see :func:`apply_front_back`)."""
    _check(coding)
    angle = torch.atan2(rot[:, 1], rot[:, 0])
    return angle / 2 if coding == "pi_periodic" else angle


def front_back_targets(yaw: torch.Tensor) -> torch.Tensor:
    """``(N,)`` int64 front/back bins (0 or 1) of headings ``yaw`` ``(N,)``: the classifier's targets."""
    return direction_targets(yaw, DIR_OFFSET, NUM_DIR_BINS)


def apply_front_back(yaw: torch.Tensor, bins: Optional[torch.Tensor]) -> torch.Tensor:
    """Headings ``(N,)``: ``yaw`` ``(N,)`` (any turn) moved into the half-turn of ``bins`` ``(N,)``
    (None: ``yaw`` unchanged)."""
    if bins is None:
        return yaw
    return apply_direction(yaw, bins, DIR_OFFSET, DIR_LIMIT_OFFSET, NUM_DIR_BINS)
