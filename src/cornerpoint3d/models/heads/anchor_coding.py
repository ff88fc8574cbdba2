"""Box <-> (heatmap cell, regression code) coding for the two dense heads.

A box is represented by one *anchor point* in BEV, splatted on the heatmap, and a
regression code read at the anchor's cell:

- :class:`CenterCoder` (CenterPoint): the anchor is the box centre. Code (8):
  ``offset (2)`` = anchor - cell in feature cells, ``z (1)`` = centre z,
  ``size (3)`` = log(l, w, h), ``rot (2)`` = (cos yaw, sin yaw).
- :class:`NearestCornerCoder` (CornerPoint3D): the anchor is the BEV corner nearest
  to the sensor (``geometry.boxes.nearest_corner_index`` semantics, measured from
  ``origin``, the frame origin by default; the data pipeline only shifts z, so the
  sensor stays at xy = 0). Code (10): the same groups, with ``offset`` the corner's
  sub-cell offset, plus ``to_center (2)`` = centre - corner in metres (BEV).
  *Corner height*: ``z`` is the height of the middle of the box's vertical edge at the
  nearest corner, which for an upright box equals the centre z. We prefer it to the
  bottom z at the corner because it keeps z independent of the regressed height
  (a wrong h would otherwise shift the decoded box) and keeps the z target identical
  to CenterPoint's, so the two heads differ only in the heatmap anchor.
  *Decoding* (:func:`~cornerpoint3d.models.heads.corner_geometry.place_from_corner`): the box
  is built around the predicted corner from size and yaw; the vector picks the candidate (of
  those for which the corner is the nearest with ``nearest_only``, the paper's rule, else of
  all four) and, with ``yaw_from_vector`` > 0, pulls the heading towards the one it implies.

Cells are ``(x, y)`` integer indices of the feature map (W along x, H along y);
feature units are ``(x - x_min) / (voxel_x * stride)``. The cell is ``floor`` of the
anchor, clamped into the map; the offset is kept exact (it may leave [0, 1) for an
anchor just outside the map, e.g. the corner of a box straddling the range edge),
so encoding then decoding reproduces the box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Sequence, Tuple

import torch

from cornerpoint3d.models.heads.corner_geometry import corners_bev, nearest_corner_index, place_from_corner

#: log-size codes are clamped to this before exp at decoding (e^5 = 148 m: no overflow early in training)
MAX_LOG_SIZE = 5.0


@dataclass(frozen=True)
class BEVMap:
    """Geometry of the head's feature map.

    Attributes:
        x_min, y_min: point-range minimum in metres.
        cell_x, cell_y: metres per feature cell (voxel size x stride).
        width, height: W (x cells) and H (y cells).
    """

    x_min: float
    y_min: float
    cell_x: float
    cell_y: float
    width: int
    height: int

    def to_cells(self, xy: torch.Tensor) -> torch.Tensor:
        """Metres ``(N, 2)`` -> feature units ``(N, 2)``."""
        mn = xy.new_tensor([self.x_min, self.y_min])
        return (xy - mn) / xy.new_tensor([self.cell_x, self.cell_y])

    def to_metres(self, uv: torch.Tensor) -> torch.Tensor:
        """Feature units ``(N, 2)`` -> metres ``(N, 2)``."""
        return uv * uv.new_tensor([self.cell_x, self.cell_y]) + uv.new_tensor([self.x_min, self.y_min])


@dataclass
class EncodedBoxes:
    """Attributes:
        cells: ``(M, 2)`` int64 ``(x, y)`` heatmap cells of the anchors.
        codes: ``(M, R)`` regression codes (branch order of the coder).
    """

    cells: torch.Tensor
    codes: torch.Tensor


class AnchorCoder:
    """Shared coding of offset / z / log size / (cos, sin) yaw; subclasses choose the anchor."""

    branches: Dict[str, int] = {"offset": 2, "z": 1, "size": 3, "rot": 2}

    def __init__(self, bev_map: BEVMap, origin: Sequence[float] = (0.0, 0.0)):
        self.bev_map = bev_map
        self.origin: Tuple[float, float] = (float(origin[0]), float(origin[1]))

    @property
    def code_size(self) -> int:
        return sum(self.branches.values())

    # -- the parts a subclass changes -------------------------------------------------------
    def anchor_points(self, boxes: torch.Tensor) -> torch.Tensor:
        """``(M, 2)`` BEV anchor points (metres) of boxes ``(M, 7)``."""
        raise NotImplementedError

    def extra_codes(self, boxes: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
        """``(M, R - 8)`` codes after the shared ones (none for the centre)."""
        return boxes.new_zeros((boxes.shape[0], 0))

    def place(self, anchors: torch.Tensor, dims: torch.Tensor, yaw: torch.Tensor,
              extra: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """``(K, 2)`` BEV centres and ``(K,)`` headings of the decoded boxes."""
        raise NotImplementedError

    # -- shared -----------------------------------------------------------------------------
    def encode(self, boxes: torch.Tensor) -> EncodedBoxes:
        """Boxes ``(M, 7)`` -> cells and codes (computed in float64, codes returned in float32)."""
        b = boxes.to(torch.float64)
        anchors = self.anchor_points(b)
        uv = self.bev_map.to_cells(anchors)
        cells = torch.floor(uv)
        cells[:, 0] = cells[:, 0].clamp(0, self.bev_map.width - 1)
        cells[:, 1] = cells[:, 1].clamp(0, self.bev_map.height - 1)
        codes = torch.cat([uv - cells, b[:, 2:3], torch.log(b[:, 3:6]), torch.cos(b[:, 6:7]),
                           torch.sin(b[:, 6:7]), self.extra_codes(b, anchors)], dim=1)
        return EncodedBoxes(cells=cells.to(torch.int64), codes=codes.to(torch.float32))

    def decode(self, cells: torch.Tensor, codes: torch.Tensor) -> torch.Tensor:
        """Cells ``(K, 2)`` (x, y indices) and codes ``(K, R)`` -> boxes ``(K, 7)`` (dtype of ``codes``)."""
        anchors = self.bev_map.to_metres(cells.to(codes.dtype) + codes[:, 0:2])
        dims = torch.exp(codes[:, 3:6].clamp(max=MAX_LOG_SIZE))
        yaw = torch.atan2(codes[:, 7], codes[:, 6])
        centers, yaw = self.place(anchors, dims[:, :2], yaw, codes[:, 8:])
        return torch.cat([centers, codes[:, 2:3], dims, yaw[:, None]], dim=1)


class CenterCoder(AnchorCoder):
    """CenterPoint: the heatmap marks the box centre."""

    def anchor_points(self, boxes: torch.Tensor) -> torch.Tensor:
        return boxes[:, 0:2]

    def place(self, anchors, dims, yaw, extra):
        return anchors, yaw


class NearestCornerCoder(AnchorCoder):
    """CornerPoint3D: the heatmap marks the BEV corner nearest to the sensor; +corner-to-centre vector."""

    branches = {**AnchorCoder.branches, "to_center": 2}

    def anchor_points(self, boxes: torch.Tensor) -> torch.Tensor:
        corners = corners_bev(boxes[:, 0:2], boxes[:, 3:5], boxes[:, 6])
        idx = nearest_corner_index(boxes, self.origin)
        return corners[torch.arange(boxes.shape[0], device=boxes.device), idx]

    def extra_codes(self, boxes, anchors):
        return boxes[:, 0:2] - anchors

    def __init__(self, bev_map: BEVMap, origin: Sequence[float] = (0.0, 0.0), yaw_from_vector: float = 0.0,
                 nearest_only: bool = True):
        super().__init__(bev_map, origin)
        self.yaw_from_vector = float(yaw_from_vector)
        self.nearest_only = bool(nearest_only)

    def place(self, anchors, dims, yaw, extra):
        if anchors.shape[0] == 0:
            return anchors, yaw
        # the corner rule's tie test wants float64; the result goes back to the codes' dtype
        c, y = place_from_corner(anchors.double(), dims.double(), yaw.double(), extra.double(), self.origin,
                                 yaw_from_vector=self.yaw_from_vector, nearest_only=self.nearest_only)
        return c.to(anchors.dtype), y.to(yaw.dtype)


CODERS = {"center": CenterCoder, "nearest_corner": NearestCornerCoder}


def make_coder(anchor: str, bev_map: BEVMap, origin: Sequence[float], yaw_from_vector: float = 0.0,
               nearest_only: bool = True) -> AnchorCoder:
    """The coder of a head config's ``anchor`` (``center`` or ``nearest_corner``).

    ``yaw_from_vector`` and ``nearest_only`` are the corner decoding's options (see
    ``HeadConfig.yaw_from_vector`` and ``HeadConfig.candidates``); the centre coder has none.
    """
    if anchor not in CODERS:
        raise ValueError(f"unknown heatmap anchor {anchor!r}")
    if anchor == "nearest_corner":
        return NearestCornerCoder(bev_map, origin, yaw_from_vector, nearest_only)
    return CODERS[anchor](bev_map, origin)
