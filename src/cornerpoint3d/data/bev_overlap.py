"""Exact yes/no test: do rotated BEV rectangles overlap with positive area?

Used by random object scaling to reject a scale that would make a box overlap
another ground-truth box (BEV IoU > 0). Two convex polygons have overlapping
interiors exactly when no separating axis exists; for rectangles the candidate
axes are the two edge directions of each (separating axis theorem), so the test
is exact, not an approximation. Boxes that only touch (an overlap of at most
``tolerance`` metres along some axis) do not count as overlapping.
"""

from __future__ import annotations

import numpy as np

from cornerpoint3d.geometry.boxes import as_boxes, corners_bev

#: Penetration (metres) along an axis at or below which two rectangles count as touching.
TOUCH_TOLERANCE = 1e-9


def bev_overlap_matrix(a: np.ndarray, b: np.ndarray, tolerance: float = TOUCH_TOLERANCE) -> np.ndarray:
    """``(N, M)`` bool: LiDAR boxes ``a`` ``(N, 7)`` and ``b`` ``(M, 7)`` overlap in BEV with positive area."""
    ba, bb = as_boxes(a), as_boxes(b)
    if len(ba) == 0 or len(bb) == 0:
        return np.zeros((len(ba), len(bb)), dtype=bool)
    ca, cb = corners_bev(ba), corners_bev(bb)  # (N, 4, 2), (M, 4, 2)

    def axes(yaw: np.ndarray) -> np.ndarray:  # (K, 2, 2): along-heading and left unit vectors
        c, s = np.cos(yaw), np.sin(yaw)
        return np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)

    # All four candidate axes for each pair: (N, M, 4, 2).
    ax_a = np.broadcast_to(axes(ba[:, 6])[:, None], (len(ba), len(bb), 2, 2))
    ax_b = np.broadcast_to(axes(bb[:, 6])[None], (len(ba), len(bb), 2, 2))
    all_axes = np.concatenate([ax_a, ax_b], axis=2)
    proj_a = np.einsum("nmkd,npd->nmkp", all_axes, ca)  # (N, M, 4, 4 corners)
    proj_b = np.einsum("nmkd,mpd->nmkp", all_axes, cb)
    penetration = np.minimum(proj_a.max(-1), proj_b.max(-1)) - np.maximum(proj_a.min(-1), proj_b.min(-1))
    return np.all(penetration > tolerance, axis=-1)
