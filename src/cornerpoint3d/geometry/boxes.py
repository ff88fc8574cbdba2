"""The one internal box type and its corners.

Box convention (the only box used inside the toolkit)
-----------------------------------------------------
A box is a row ``(x, y, z, l, w, h, yaw)`` of a float array of shape ``(N, 7)``:

- ``x, y, z``: the centre of the box (not the bottom), in the frame the boxes
  live in (normally the LiDAR frame: x forward, y left, z up, origin at the
  sensor);
- ``l, w, h``: length along the heading, width, height, all > 0, in metres;
- ``yaw``: heading, counter-clockwise from +x about +z, in radians.

BEV corner order
----------------
``corners_bev`` returns the four BEV corners counter-clockwise (seen from
above, +z towards the viewer), starting at the front-left corner:

====  ===========  ==================  =====================
idx   name         local (along, left)
====  ===========  ==================  =====================
0     front-left   (+l/2, +w/2)
1     rear-left    (-l/2, +w/2)
2     rear-right   (-l/2, -w/2)
3     front-right  (+l/2, -w/2)
====  ===========  ==================  =====================

Counter-clockwise order is what the polygon clipping in ``iou.py`` relies on.

Nearest corner
--------------
The nearest corner of a box is the BEV corner closest to the origin of the
frame (the sensor). When two corners are equidistant within ``TIE_TOLERANCE``
(a box seen exactly side-on or head-on), the one with the lowest index in the
order above wins, so the choice is deterministic and frame-independent of
floating-point noise.

All functions here are numpy-only (no torch) and vectorised over boxes.
"""

from __future__ import annotations

from typing import Optional

import numba
import numpy as np

BOX_DIM = 7
X, Y, Z, L, W, H, YAW = range(7)

#: Local (along-heading, left) unit offsets of the BEV corners, in the documented order.
CORNER_SIGNS_BEV = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]])
CORNER_NAMES = ("front-left", "rear-left", "rear-right", "front-right")

#: Two corners closer than this (metres) in distance to the origin count as a tie.
TIE_TOLERANCE = 1e-6


def as_boxes(boxes: np.ndarray) -> np.ndarray:
    """Return ``boxes`` as a float64 ``(N, 7)`` array (a single box becomes ``(1, 7)``)."""
    b = np.asarray(boxes, dtype=np.float64)
    if b.ndim == 1:
        b = b[None, :]
    if b.ndim != 2 or b.shape[1] != BOX_DIM:
        raise ValueError(f"boxes must have shape (N, 7) = (x, y, z, l, w, h, yaw), got {b.shape}")
    return b


def wrap_angle(angle: np.ndarray, period: float = 2 * np.pi) -> np.ndarray:
    """Map angles into ``[-period/2, period/2)``."""
    a = np.asarray(angle, dtype=np.float64)
    return (a + period / 2) % period - period / 2


def normalize_yaw(angle: np.ndarray) -> np.ndarray:
    """Map angles (radians) into ``(-pi, pi]``: the same heading, the printed convention."""
    return -wrap_angle(-np.asarray(angle, dtype=np.float64))


def rotation_2d(yaw: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(N, 2, 2)`` turning local (along, left) into frame (x, y)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def corners_bev(boxes: np.ndarray) -> np.ndarray:
    """BEV corners ``(N, 4, 2)`` in the documented counter-clockwise order."""
    b = as_boxes(boxes)
    local = CORNER_SIGNS_BEV[None] * b[:, None, [L, W]]  # (N, 4, 2)
    c, s = np.cos(b[:, YAW])[:, None], np.sin(b[:, YAW])[:, None]
    x = local[..., 0] * c - local[..., 1] * s + b[:, None, X]
    y = local[..., 0] * s + local[..., 1] * c + b[:, None, Y]
    return np.stack([x, y], -1)


def corners_3d(boxes: np.ndarray) -> np.ndarray:
    """3D corners ``(N, 8, 3)``: the BEV order at the bottom (0-3), then at the top (4-7)."""
    b = as_boxes(boxes)
    bev = corners_bev(b)
    zb = (b[:, Z] - b[:, H] / 2)[:, None, None]
    zt = (b[:, Z] + b[:, H] / 2)[:, None, None]
    bottom = np.concatenate([bev, np.broadcast_to(zb, bev.shape[:2] + (1,))], -1)
    top = np.concatenate([bev, np.broadcast_to(zt, bev.shape[:2] + (1,))], -1)
    return np.concatenate([bottom, top], 1)


def nearest_corner_index(boxes: np.ndarray, origin: np.ndarray = (0.0, 0.0)) -> np.ndarray:
    """Index ``(N,)`` (0-3, see the module doc) of each box's BEV corner nearest to ``origin``.

    Ties within ``TIE_TOLERANCE`` go to the lowest index.
    """
    corners = corners_bev(boxes)
    d = np.linalg.norm(corners - np.asarray(origin, dtype=np.float64)[None, None, :], axis=-1)
    dmin = d.min(axis=1, keepdims=True)
    # argmax returns the first True: the lowest index among the (near-)minimal corners.
    return np.argmax(d <= dmin + TIE_TOLERANCE, axis=1)


def nearest_corner(boxes: np.ndarray, origin: np.ndarray = (0.0, 0.0)) -> np.ndarray:
    """BEV coordinates ``(N, 2)`` of each box's nearest corner to ``origin``."""
    corners = corners_bev(boxes)
    idx = nearest_corner_index(boxes, origin)
    return corners[np.arange(len(corners)), idx]


@numba.njit(cache=True)
def _inside(p: np.ndarray, i: int, b: np.ndarray, j: int, c: float, s: float, half_l: float, half_w: float,
            half_h: float) -> bool:
    """Whether point i lies in box j (the one test every path uses, float64 as numpy's)."""
    dz = p[i, 2] - b[j, Z]
    if not np.abs(dz) <= half_h:  # (written so that a NaN height is outside too)
        return False
    dx, dy = p[i, 0] - b[j, X], p[i, 1] - b[j, Y]
    along = dx * c + dy * s
    left = -dx * s + dy * c
    return np.abs(along) <= half_l and np.abs(left) <= half_w


@numba.njit(cache=True)
def _points_in_boxes_kernel(p: np.ndarray, b: np.ndarray, margin: float, want_mask: bool, stop_at: int):
    """``(P, B)`` mask of :func:`points_in_boxes` (``(0, B)`` unless ``want_mask``) and the ``(B,)``
    counts (without the mask, a box's count stops growing at ``stop_at`` when that is positive).

    The points are first binned along x (1 m bins, a counting sort): each box then tests
    only the points of the bins its footprint can reach (its half-diagonal plus one bin on
    each side, so float rounding cannot hide a point), with the same per-point test as a
    full scan: the same mask, at a fraction of the work for a frame of 100k+ points.
    """
    n_points, n_boxes = p.shape[0], b.shape[0]
    out = np.zeros((n_points if want_mask else 0, n_boxes), dtype=np.bool_)
    inside_count = np.zeros(n_boxes, dtype=np.int64)
    x_min, x_max = np.inf, -np.inf
    for i in range(n_points):
        x = p[i, 0]
        if np.isfinite(x):
            x_min, x_max = min(x_min, x), max(x_max, x)
    if not x_min <= x_max:
        return out, inside_count  # no finite point: none is inside anything
    width = max(1.0, (x_max - x_min) / 65536.0)
    n_bins = int((x_max - x_min) / width) + 1
    counts = np.zeros(n_bins + 1, dtype=np.int64)
    for i in range(n_points):
        if np.isfinite(p[i, 0]):
            counts[int((p[i, 0] - x_min) / width) + 1] += 1
    for k in range(n_bins):
        counts[k + 1] += counts[k]  # counts[k]: the first slot of bin k
    order = np.empty(counts[n_bins], dtype=np.int64)
    fill = counts[:n_bins].copy()
    for i in range(n_points):
        if np.isfinite(p[i, 0]):
            k = int((p[i, 0] - x_min) / width)
            order[fill[k]] = i
            fill[k] += 1
    for j in range(n_boxes):
        c, s = np.cos(b[j, YAW]), np.sin(b[j, YAW])
        half_l, half_w, half_h = b[j, L] / 2 + margin, b[j, W] / 2 + margin, b[j, H] / 2 + margin
        reach = np.sqrt(half_l * half_l + half_w * half_w)
        if not np.isfinite(reach + b[j, X]):
            continue  # a box with NaN geometry holds no point (every comparison is False)
        lo = max(int(np.floor((b[j, X] - reach - x_min) / width)) - 1, 0)
        hi = min(int(np.floor((b[j, X] + reach - x_min) / width)) + 1, n_bins - 1)
        for k in range(lo, hi + 1):
            for q in range(counts[k], counts[k + 1]):
                i = order[q]
                if _inside(p, i, b, j, c, s, half_l, half_w, half_h):
                    inside_count[j] += 1
                    if want_mask:
                        out[i, j] = True
            if not want_mask and 0 < stop_at <= inside_count[j]:
                break
    return out, inside_count


def _point_box_arrays(points: np.ndarray, boxes: np.ndarray):
    """The kernel's inputs: xyz as they are when float32 or float64 (the kernel widens each value
    to float64 exactly, so no copy of the frame is needed), else as float64; the boxes contiguous."""
    p = np.asarray(points)
    if p.dtype not in (np.float32, np.float64):
        p = p.astype(np.float64)
    return p[:, :3], np.ascontiguousarray(as_boxes(boxes))


def points_in_boxes(points: np.ndarray, boxes: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Boolean mask ``(N_points, N_boxes)``: which points lie inside which boxes.

    A point is inside when ``|along| <= l/2 + margin``, ``|left| <= w/2 + margin`` and
    ``|dz| <= h/2 + margin`` in the box's frame, computed in float64 (a compiled loop over
    the points near each box: no ``(P, B, 3)`` temporaries).

    Args:
        points: ``(P, >=3)`` points; only xyz is used.
        boxes: ``(B, 7)`` boxes in the same frame.
        margin: grow every box by this much on each side (metres).
    """
    p, b = _point_box_arrays(points, boxes)
    if len(b) == 0 or len(p) == 0:
        return np.zeros((len(p), len(b)), dtype=bool)
    return _points_in_boxes_kernel(p, b, float(margin), True, 0)[0]


def count_points_in_boxes(points: np.ndarray, boxes: np.ndarray, margin: float = 0.0,
                          at_most: Optional[int] = None) -> np.ndarray:
    """``(N_boxes,)`` int64: how many points lie inside each box, as ``points_in_boxes(...).sum(0)``
    without building the mask. ``at_most``: stop counting a box there (enough to compare a count
    with a threshold; the count returned is then ``>= at_most`` or exact)."""
    p, b = _point_box_arrays(points, boxes)
    if len(b) == 0 or len(p) == 0:
        return np.zeros(len(b), dtype=np.int64)
    return _points_in_boxes_kernel(p, b, float(margin), False, int(at_most or 0))[1]


def to_local(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Points ``(P, 3)`` expressed in one box's frame (centre at 0, heading along +x)."""
    b = as_boxes(box)[0]
    d = np.asarray(points, dtype=np.float64)[:, :3] - b[:3]
    c, s = np.cos(b[YAW]), np.sin(b[YAW])
    return np.stack([d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c, d[:, 2]], -1)


def from_local(points: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_local`."""
    b = as_boxes(box)[0]
    p = np.asarray(points, dtype=np.float64)[:, :3]
    c, s = np.cos(b[YAW]), np.sin(b[YAW])
    return np.stack([p[:, 0] * c - p[:, 1] * s + b[X], p[:, 0] * s + p[:, 1] * c + b[Y], p[:, 2] + b[Z]], -1)
