"""Exact rotated-box overlap: BEV intersection area, BEV IoU and 3D IoU (CPU, float64).

The intersection of two rotated rectangles is computed exactly by convex polygon
clipping (Sutherland-Hodgman: the first rectangle is clipped by the four edge
half-planes of the second) in float64, inside numba ``@njit`` kernels. A cheap
bounding-circle test rejects pairs that cannot overlap before any clipping.

Box layouts
-----------
- **Camera BEV** (the evaluation frame, as the KITTI devkit): rows
  ``(x, z, l, w, ry)``; the corner at local offset ``(a, b)`` (``a`` along l,
  ``b`` along w) is ``(x + a cos ry + b sin ry, z - a sin ry + b cos ry)``
  (see ``geometry.frames``).
- **LiDAR BEV**: rows ``(x, y, l, w, yaw)``; the corner is
  ``(x + a cos yaw - b sin yaw, y + a sin yaw + b cos yaw)`` (``geometry.boxes``).
  A camera row is the LiDAR-formula row with the angle negated, so both share one
  kernel (``angle_sign`` = -1 for camera rows, +1 for LiDAR rows).
- **Camera 3D evaluation boxes** ``(x, y, z, l, h, w, ry)``: ``(x, y, z)`` the
  bottom centre, camera y pointing down, so a box spans ``[y - h, y]`` vertically.
- **LiDAR 3D boxes** ``(x, y, z, l, w, h, yaw)`` (centre; spans ``[z-h/2, z+h/2]``).

Robustness: the clip uses signed distances to each clipping line; an edge that
crosses a line is cut at ``t = d_p / (d_p - d_q)``, which always lies on the
segment, so near-parallel edges cannot produce far-away points. Points on a
clipping line count as inside, so touching boxes give area 0 and identical or
nested boxes give the smaller area (up to rounding, ~1e-12 relative).
"""

from __future__ import annotations

import numpy as np

from cornerpoint3d.geometry.kernel_cache import kernel

_MAX_VERTS = 16  # a clipped quad has at most 8 vertices; room to spare


@kernel
def _corners(x: float, y: float, l: float, w: float, ang: float, out: np.ndarray) -> None:
    """Fill ``out`` (4, 2) with the counter-clockwise corners (LiDAR formula, angle ``ang``)."""
    c = np.cos(ang)
    s = np.sin(ang)
    hl = 0.5 * abs(l)
    hw = 0.5 * abs(w)
    # (a, b) = (+,+), (-,+), (-,-), (+,-): counter-clockwise in the LiDAR formula
    sa = (1.0, -1.0, -1.0, 1.0)
    sb = (1.0, 1.0, -1.0, -1.0)
    for k in range(4):
        a = sa[k] * hl
        b = sb[k] * hw
        out[k, 0] = x + a * c - b * s
        out[k, 1] = y + a * s + b * c


@kernel
def convex_intersection_area(p: np.ndarray, q: np.ndarray) -> float:
    """Area of the intersection of two convex counter-clockwise polygons ``p`` (n,2), ``q`` (m,2).

    Sutherland-Hodgman: ``p`` is clipped by every edge half-plane of ``q``.
    Both polygons must be counter-clockwise (positive signed area).
    """
    buf_a = np.empty((_MAX_VERTS, 2))
    buf_b = np.empty((_MAX_VERTS, 2))
    n = p.shape[0]
    for i in range(n):
        buf_a[i, 0] = p[i, 0]
        buf_a[i, 1] = p[i, 1]
    m = q.shape[0]
    for e in range(m):
        if n == 0:
            return 0.0
        ax = q[e, 0]
        ay = q[e, 1]
        bx = q[(e + 1) % m, 0]
        by = q[(e + 1) % m, 1]
        ex = bx - ax
        ey = by - ay
        k = 0
        for i in range(n):
            px = buf_a[i, 0]
            py = buf_a[i, 1]
            j = (i + 1) % n
            qx = buf_a[j, 0]
            qy = buf_a[j, 1]
            # signed distance (times |e|) of the points to the left of edge a->b
            dp = ex * (py - ay) - ey * (px - ax)
            dq = ex * (qy - ay) - ey * (qx - ax)
            if dp >= 0.0:
                buf_b[k, 0] = px
                buf_b[k, 1] = py
                k += 1
                if dq < 0.0 and dp > 0.0:
                    t = dp / (dp - dq)
                    buf_b[k, 0] = px + t * (qx - px)
                    buf_b[k, 1] = py + t * (qy - py)
                    k += 1
            elif dq > 0.0:
                t = dp / (dp - dq)
                buf_b[k, 0] = px + t * (qx - px)
                buf_b[k, 1] = py + t * (qy - py)
                k += 1
        n = k
        tmp = buf_a
        buf_a = buf_b
        buf_b = tmp
    if n < 3:
        return 0.0
    area2 = 0.0
    for i in range(n):
        j = (i + 1) % n
        area2 += buf_a[i, 0] * buf_a[j, 1] - buf_a[j, 0] * buf_a[i, 1]
    return max(0.5 * area2, 0.0)


@kernel
def rect_intersection_area(x1: float, y1: float, l1: float, w1: float, a1: float,
                           x2: float, y2: float, l2: float, w2: float, a2: float,
                           ca: np.ndarray, cb: np.ndarray) -> float:
    """Intersection area of two rotated rectangles (LiDAR corner formula, angles ``a1``, ``a2``).

    ``ca`` and ``cb`` are (4, 2) scratch arrays. Pairs whose bounding circles are
    apart are rejected without clipping.
    """
    dx = x1 - x2
    dy = y1 - y2
    r = 0.5 * (np.sqrt(l1 * l1 + w1 * w1) + np.sqrt(l2 * l2 + w2 * w2))
    if dx * dx + dy * dy >= r * r:
        return 0.0
    _corners(x1, y1, l1, w1, a1, ca)
    _corners(x2, y2, l2, w2, a2, cb)
    return convex_intersection_area(ca, cb)


@kernel
def _pairwise_area(a: np.ndarray, b: np.ndarray, sign: float) -> np.ndarray:
    n = a.shape[0]
    m = b.shape[0]
    out = np.zeros((n, m))
    ca = np.empty((4, 2))
    cb = np.empty((4, 2))
    for i in range(n):
        for j in range(m):
            out[i, j] = rect_intersection_area(a[i, 0], a[i, 1], a[i, 2], a[i, 3], sign * a[i, 4],
                                               b[j, 0], b[j, 1], b[j, 2], b[j, 3], sign * b[j, 4],
                                               ca, cb)
    return out


def _as_rows(boxes: np.ndarray, width: int, what: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(boxes, dtype=np.float64))
    if arr.ndim == 1 and arr.size == width:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{what} must have shape (N, {width}), got {arr.shape}")
    return arr


def _angle_sign(frame: str) -> float:
    if frame == "camera":
        return -1.0
    if frame == "lidar":
        return 1.0
    raise ValueError(f"frame must be 'camera' or 'lidar', got {frame!r}")


def bev_intersection_area(a: np.ndarray, b: np.ndarray, frame: str = "camera") -> np.ndarray:
    """Pairwise BEV intersection areas ``(N, M)`` of BEV rows ``a`` (N, 5) and ``b`` (M, 5).

    ``frame="camera"``: rows ``(x, z, l, w, ry)``; ``frame="lidar"``: rows ``(x, y, l, w, yaw)``.
    """
    a = _as_rows(a, 5, "a")
    b = _as_rows(b, 5, "b")
    return _pairwise_area(a, b, _angle_sign(frame))


def iou_from_intersection(inter: np.ndarray, area_a: np.ndarray, area_b: np.ndarray) -> np.ndarray:
    """IoU ``inter / (A + B - inter)`` for an (N, M) intersection and (N,), (M,) sizes; 0 where the union is 0."""
    union = area_a[:, None] + area_b[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return out


def bev_iou(a: np.ndarray, b: np.ndarray, frame: str = "camera") -> np.ndarray:
    """Pairwise BEV IoU ``(N, M)`` of BEV rows ``a`` (N, 5) and ``b`` (M, 5) (see :func:`bev_intersection_area`)."""
    a = _as_rows(a, 5, "a")
    b = _as_rows(b, 5, "b")
    inter = _pairwise_area(a, b, _angle_sign(frame))
    return iou_from_intersection(inter, np.abs(a[:, 2] * a[:, 3]), np.abs(b[:, 2] * b[:, 3]))


def height_overlap_camera(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Vertical overlap ``(N, M)`` of camera boxes (N, 7), (M, 7): ``min(y) - max(y - h)``, clamped at 0."""
    top = np.maximum((a[:, 1] - a[:, 4])[:, None], (b[:, 1] - b[:, 4])[None, :])
    bottom = np.minimum(a[:, 1][:, None], b[:, 1][None, :])
    return np.maximum(bottom - top, 0.0)


def iou_3d(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise 3D IoU ``(N, M)`` of camera evaluation boxes ``(x, y, z, l, h, w, ry)``.

    BEV intersection in the (x, z) plane times the vertical overlap of
    ``[y - h, y]`` (camera y down, bottom centre), over the union of volumes, as
    the KITTI devkit computes it.
    """
    a = _as_rows(a, 7, "a")
    b = _as_rows(b, 7, "b")
    inter_bev = _pairwise_area(np.ascontiguousarray(a[:, [0, 2, 3, 5, 6]]),
                               np.ascontiguousarray(b[:, [0, 2, 3, 5, 6]]), -1.0)
    inter = inter_bev * height_overlap_camera(a, b)
    vol_a = a[:, 3] * a[:, 4] * a[:, 5]
    vol_b = b[:, 3] * b[:, 4] * b[:, 5]
    return iou_from_intersection(inter, vol_a, vol_b)


def iou_3d_lidar(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise 3D IoU ``(N, M)`` of LiDAR boxes ``(x, y, z, l, w, h, yaw)`` (centre, z up)."""
    a = _as_rows(a, 7, "a")
    b = _as_rows(b, 7, "b")
    inter_bev = _pairwise_area(np.ascontiguousarray(a[:, [0, 1, 3, 4, 6]]),
                               np.ascontiguousarray(b[:, [0, 1, 3, 4, 6]]), 1.0)
    lo = np.maximum((a[:, 2] - a[:, 5] / 2)[:, None], (b[:, 2] - b[:, 5] / 2)[None, :])
    hi = np.minimum((a[:, 2] + a[:, 5] / 2)[:, None], (b[:, 2] + b[:, 5] / 2)[None, :])
    inter = inter_bev * np.maximum(hi - lo, 0.0)
    return iou_from_intersection(inter, a[:, 3] * a[:, 4] * a[:, 5], b[:, 3] * b[:, 4] * b[:, 5])
