"""The corner head's geometry: the candidate boxes a corner and a corner-to-centre vector imply.

The BEV corner rules themselves (corners, nearest corner, angle wrapping) are the shared
torch box operations of :mod:`cornerpoint3d.models.ops.corners` (re-exported here), which
follow :mod:`cornerpoint3d.geometry.boxes`. Works on any device; the callers use float64
for the tie test.
"""

from __future__ import annotations

from typing import Sequence

import torch

from cornerpoint3d.models.ops.corners import (  # noqa: F401  (re-exported)
    corner_signs, corners_bev, nearest_corner_index, nearest_index, rotate, wrap_angle,
)


def candidate_centers(corner: torch.Tensor, dims: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """``(K, 4, 2)``: the centre of the box of size ``dims`` (K, 2) and ``yaw`` (K,) whose corner ``j``
    lies at ``corner`` (K, 2), for j = FL, RL, RR, FR."""
    local = corner_signs(corner)[None] * dims[:, None, :] / 2
    return corner[:, None, :] - rotate(local, yaw[:, None])


def candidate_validity(corner: torch.Tensor, dims: torch.Tensor, yaw: torch.Tensor,
                       origin: Sequence[float]) -> torch.Tensor:
    """``(K, 4)`` bool: whether ``corner`` is the nearest corner (to ``origin``) of candidate box j.

    Geometrically at least one candidate always qualifies: seen from the box frame, the origin
    lies in the quadrant of the nearest corner, and along each axis at least one of the two
    placements of the box puts the origin on the corner's side; both do when the origin is
    closer than half the box's extent to the corner along that axis. So one or two candidates
    qualify (two: the paper's ambiguous case), four only when the origin is within half a box
    length and half a box width of the corner (an object touching the sensor).
    """
    centers = candidate_centers(corner, dims, yaw)  # (K, 4, 2)
    k = corner.shape[0]
    local = corner_signs(corner)[None, None] * dims[:, None, None, :] / 2
    cand_corners = rotate(local, yaw[:, None, None]) + centers[:, :, None, :]  # (K, 4 cand, 4 corners, 2)
    nearest = nearest_index(cand_corners.reshape(k * 4, 4, 2), origin).reshape(k, 4)
    return nearest == torch.arange(4, device=corner.device)[None]


def pick_candidate(dist: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """``(K,)`` index of the valid candidate with the smallest ``dist`` ``(K, 4)``; rows without a
    valid candidate take the overall smallest ``dist``."""
    masked = torch.where(valid, dist, torch.full_like(dist, float("inf")))
    return torch.where(valid.any(dim=1), masked.argmin(dim=1), dist.argmin(dim=1))


def select_candidate(corner: torch.Tensor, dims: torch.Tensor, yaw: torch.Tensor,
                     to_center: torch.Tensor, origin: Sequence[float]) -> torch.Tensor:
    """Centres ``(K, 2)`` of the boxes built from a predicted nearest corner, the paper's rule.

    Of the four boxes of size ``dims`` (K, 2) and heading ``yaw`` (K,) having ``corner`` (K, 2)
    as one of their corners, keep those for which it is the nearest corner to ``origin`` (one or
    two, see :func:`candidate_validity`: the paper's Figure "corner-box relationship" (c)), and take
    the one whose centre is closest to ``corner + to_center`` (the predicted corner-to-centre
    vector, (d)). If none qualifies -- only possible through floating-point ties, see
    :func:`candidate_validity` -- the candidate closest to ``corner + to_center`` among all four
    is taken.
    """
    return place_from_corner(corner, dims, yaw, to_center, origin, nearest_only=True)[0]


def vector_yaw(dims: torch.Tensor, to_center: torch.Tensor, choice: torch.Tensor) -> torch.Tensor:
    """``(K,)`` heading that puts the centre of the box of size ``dims`` (K, 2), whose corner
    ``choice`` (K,) is the keypoint, exactly along ``to_center`` (K, 2) from that corner.

    In the box frame the corner-to-centre vector of corner j is ``-signs_j * (l/2, w/2)``; the
    heading rotates it onto ``to_center``.
    """
    local = -corner_signs(dims)[choice] * dims / 2
    return wrap_angle(torch.atan2(to_center[:, 1], to_center[:, 0]) - torch.atan2(local[:, 1], local[:, 0]))


def place_from_corner(corner: torch.Tensor, dims: torch.Tensor, yaw: torch.Tensor, to_center: torch.Tensor,
                      origin: Sequence[float], yaw_from_vector: float = 0.0, max_yaw_change: float = 0.5,
                      nearest_only: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """Centres ``(K, 2)`` and headings ``(K,)`` of the boxes built from predicted nearest corners.

    Candidates: the four boxes of size ``dims`` (K, 2) and heading ``yaw`` (K,) that have
    ``corner`` (K, 2) as a corner. With ``nearest_only`` (the paper's rule, see
    :func:`select_candidate`) only those for which it is the nearest corner to ``origin`` may be
    chosen; otherwise all four may. Of these, the one whose centre is closest to
    ``corner + to_center`` is taken.

    With ``yaw_from_vector`` = w > 0 the heading then moves by ``w * wrap(vector_yaw - yaw)``
    towards the heading implied by the corner-to-centre vector for that candidate
    (:func:`vector_yaw`), and the centre is rebuilt from the same corner. The predicted corner
    never moves. The move is not made (the yaw head is kept) when the two headings differ by
    more than ``max_yaw_change`` radians (the vector points at another box) or, with
    ``nearest_only``, when the corner would stop being the nearest corner of the moved box.

    Why ``nearest_only=False`` exists: the nearest-corner test is made with the *predicted*
    heading, and for a car seen nearly end-on or abreast a heading error of a few degrees
    flips which candidates pass it, so the right box is ruled out and a box on another side of
    the corner is built instead (a miss and a false positive at once).
    """
    centers = candidate_centers(corner, dims, yaw)
    dist = torch.linalg.norm(centers - (corner + to_center)[:, None, :], dim=-1)
    if nearest_only:
        choice = pick_candidate(dist, candidate_validity(corner, dims, yaw, origin))
    else:
        choice = dist.argmin(dim=1)
    rows = torch.arange(corner.shape[0], device=corner.device)
    if yaw_from_vector <= 0.0 or corner.shape[0] == 0:
        return centers[rows, choice], yaw
    delta = wrap_angle(vector_yaw(dims, to_center, choice) - yaw)
    moved = wrap_angle(yaw + yaw_from_vector * delta)
    moved_centers = candidate_centers(corner, dims, moved)[rows, choice]
    use = delta.abs() <= max_yaw_change
    if nearest_only:
        use &= candidate_validity(corner, dims, moved, origin)[rows, choice]
    return (torch.where(use[:, None], moved_centers, centers[rows, choice]), torch.where(use, moved, yaw))
