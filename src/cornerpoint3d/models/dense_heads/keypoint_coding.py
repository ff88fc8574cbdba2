"""Box <-> (heatmap cell, regression code) coding for the two heatmap heads.

A box is represented by one *keypoint* in BEV, splatted on the heatmap, and a
regression code read at the keypoint's cell (the word "anchor" is kept for SECOND's
anchor boxes, ``models.ops.anchors``):

- :class:`CentreCoder` (CenterPoint, keypoint ``centre``): the box centre. Code (8):
  ``offset (2)`` = keypoint - cell in feature cells, ``z (1)`` = centre z,
  ``size (3)`` = log(l, w, h), ``rot (2)`` = (cos yaw, sin yaw), or (cos 2 yaw, sin 2 yaw) with
  the ``pi_periodic`` heading coding (:mod:`~cornerpoint3d.models.dense_heads.heading_coding`;
  the front/back bin is then the head's separate ``dir`` branch, handed to :meth:`KeypointCoder.decode`).
- :class:`NearestCornerCoder` (CornerPoint3D, keypoint ``corner``): the BEV corner nearest
  to the sensor (``geometry.boxes.nearest_corner_index`` semantics, measured from
  ``origin``, the frame origin by default; the data pipeline only shifts z, so the
  sensor stays at xy = 0). Code (10): the same groups, with ``offset`` the corner's
  sub-cell offset, plus ``to_center (2)`` = centre - corner in metres (BEV).
  *Corner height*: ``z`` is the height of the middle of the box's vertical edge at the
  nearest corner, which for an upright box equals the centre z. We prefer it to the
  bottom z at the corner because it keeps z independent of the regressed height
  (a wrong h would otherwise shift the decoded box) and keeps the z target identical
  to CenterPoint's, so the two heads differ only in the heatmap keypoint.
  *Decoding* (:func:`~cornerpoint3d.models.dense_heads.corner_geometry.place_from_corner`): the box
  is built around the predicted corner from size and yaw; the vector picks the candidate (of
  those for which the corner is the nearest with ``nearest_only``, the paper's rule, else of
  all four) and, with ``yaw_from_vector`` > 0, pulls the heading towards the one it implies.

Cells are ``(x, y)`` integer indices of the feature map (W along x, H along y);
feature units are ``(x - x_min) / (voxel_x * stride)`` of the detector's
:class:`~cornerpoint3d.models.bev_grid.BEVGrid`, handed to every call. The cell is ``floor``
of the keypoint, clamped into the map; the offset is kept exact (it may leave [0, 1) for a
keypoint just outside the map, e.g. the corner of a box straddling the range edge),
so encoding then decoding reproduces the box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Tuple

import torch

from cornerpoint3d.models.bev_grid import BEVGrid
from cornerpoint3d.models.dense_heads.corner_geometry import corners_bev, nearest_corner_index, place_from_corner
from cornerpoint3d.models.dense_heads.heading_coding import apply_front_back, decode_heading, encode_heading

#: log-size codes are clamped to this before exp at decoding (e^5 = 148 m: no overflow early in training)
MAX_LOG_SIZE = 5.0


@dataclass
class EncodedBoxes:
    """Attributes:
        cells: ``(M, 2)`` int64 ``(x, y)`` heatmap cells of the keypoints.
        codes: ``(M, R)`` regression codes (branch order of the coder).
    """

    cells: torch.Tensor
    codes: torch.Tensor


class KeypointCoder:
    """Shared coding of offset / z / log size / heading; subclasses choose the keypoint.

    Args:
        origin: BEV point the nearest corner is measured from (the corner coder's).
        heading: ``cos_sin`` or ``pi_periodic`` (``HeatmapHeadConfig.heading_coding``).
    """

    branches: Dict[str, int] = {"offset": 2, "z": 1, "size": 3, "rot": 2}

    def __init__(self, origin: Sequence[float] = (0.0, 0.0), heading: str = "cos_sin"):
        self.origin: Tuple[float, float] = (float(origin[0]), float(origin[1]))
        encode_heading(torch.zeros(0), heading)  # checks the name
        self.heading = heading

    @property
    def code_size(self) -> int:
        return sum(self.branches.values())

    # -- the parts a subclass changes -------------------------------------------------------
    def keypoints(self, boxes: torch.Tensor) -> torch.Tensor:
        """``(M, 2)`` BEV keypoints (metres) of boxes ``(M, 7)``."""
        raise NotImplementedError

    def extra_codes(self, boxes: torch.Tensor, keypoints: torch.Tensor) -> torch.Tensor:
        """``(M, R - 8)`` codes after the shared ones (none for the centre)."""
        return boxes.new_zeros((boxes.shape[0], 0))

    def place(self, keypoints: torch.Tensor, dims: torch.Tensor, yaw: torch.Tensor,
              extra: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        """``(K, 2)`` BEV centres and ``(K,)`` headings of the decoded boxes."""
        raise NotImplementedError

    # -- shared -----------------------------------------------------------------------------
    def encode(self, boxes: torch.Tensor, grid: BEVGrid) -> EncodedBoxes:
        """Boxes ``(M, 7)`` -> cells and codes on ``grid`` (computed in float64, codes returned in float32)."""
        b = boxes.to(torch.float64)
        keypoints = self.keypoints(b)
        uv = grid.to_cells(keypoints)
        cells = torch.floor(uv)
        cells[:, 0] = cells[:, 0].clamp(0, grid.width - 1)
        cells[:, 1] = cells[:, 1].clamp(0, grid.height - 1)
        codes = torch.cat([uv - cells, b[:, 2:3], torch.log(b[:, 3:6]), encode_heading(b[:, 6], self.heading),
                           self.extra_codes(b, keypoints)], dim=1)
        return EncodedBoxes(cells=cells.to(torch.int64), codes=codes.to(torch.float32))

    def decode(self, cells: torch.Tensor, codes: torch.Tensor, grid: BEVGrid,
               front_back: Optional[torch.Tensor] = None) -> torch.Tensor:
        """Cells ``(K, 2)`` (x, y indices on ``grid``) and codes ``(K, R)`` -> boxes ``(K, 7)`` (dtype of ``codes``).

        ``front_back`` ``(K,)``: the front/back bins of the ``pi_periodic`` coding (the ``dir``
        branch's argmax; :func:`~cornerpoint3d.models.dense_heads.heading_coding.apply_front_back`);
        None leaves such a heading modulo pi. The BEV rectangle does not depend on it: both
        coders' placements turn with the heading by pi (the corner coder's four candidate boxes
        for ``t`` and ``t + pi`` are the same). Torch ops only, differentiable in ``codes``.
        """
        keypoints = grid.to_metres(cells.to(codes.dtype) + codes[:, 0:2])
        dims = torch.exp(codes[:, 3:6].clamp(max=MAX_LOG_SIZE))
        yaw = decode_heading(codes[:, 6:8], self.heading)
        centers, yaw = self.place(keypoints, dims[:, :2], yaw, codes[:, 8:])
        if self.heading == "pi_periodic":
            yaw = apply_front_back(yaw, front_back)
        return torch.cat([centers, codes[:, 2:3], dims, yaw[:, None]], dim=1)


class CentreCoder(KeypointCoder):
    """CenterPoint: the heatmap marks the box centre."""

    def keypoints(self, boxes: torch.Tensor) -> torch.Tensor:
        return boxes[:, 0:2]

    def place(self, keypoints, dims, yaw, extra):
        return keypoints, yaw


class NearestCornerCoder(KeypointCoder):
    """CornerPoint3D: the heatmap marks the BEV corner nearest to the sensor; +corner-to-centre vector."""

    branches = {**KeypointCoder.branches, "to_center": 2}

    def keypoints(self, boxes: torch.Tensor) -> torch.Tensor:
        corners = corners_bev(boxes[:, 0:2], boxes[:, 3:5], boxes[:, 6])
        idx = nearest_corner_index(boxes, self.origin)
        return corners[torch.arange(boxes.shape[0], device=boxes.device), idx]

    def extra_codes(self, boxes, keypoints):
        return boxes[:, 0:2] - keypoints

    def __init__(self, origin: Sequence[float] = (0.0, 0.0), yaw_from_vector: float = 0.0,
                 nearest_only: bool = True, heading: str = "cos_sin"):
        super().__init__(origin, heading)
        self.yaw_from_vector = float(yaw_from_vector)
        self.nearest_only = bool(nearest_only)

    def place(self, keypoints, dims, yaw, extra):
        if keypoints.shape[0] == 0:
            return keypoints, yaw
        # the corner rule's tie test wants float64; the result goes back to the codes' dtype
        c, y = place_from_corner(keypoints.double(), dims.double(), yaw.double(), extra.double(), self.origin,
                                 yaw_from_vector=self.yaw_from_vector, nearest_only=self.nearest_only)
        return c.to(keypoints.dtype), y.to(yaw.dtype)


CODERS = {"centre": CentreCoder, "corner": NearestCornerCoder}


def make_coder(keypoint: str, origin: Sequence[float], yaw_from_vector: float = 0.0,
               nearest_only: bool = True, heading: str = "cos_sin") -> KeypointCoder:
    """The coder of a heatmap head's keypoint (``centre`` or ``corner``, ``HeatmapHeadConfig.keypoint``).

    ``yaw_from_vector`` and ``nearest_only`` are the corner decoding's options (see
    ``HeatmapHeadConfig.yaw_from_vector`` and ``candidates``); the centre coder has none.
    ``heading`` is ``HeatmapHeadConfig.heading_coding``, for both.
    """
    if keypoint not in CODERS:
        raise ValueError(f"unknown heatmap keypoint {keypoint!r}")
    if keypoint == "corner":
        return NearestCornerCoder(origin, yaw_from_vector, nearest_only, heading)
    return CODERS[keypoint](origin, heading)
