"""The BEV IoU *as the released EdgeHead CS kernel computes it* (for the ``released`` CS-BEV only).

The released CS-BEV (``rotate_iou_1_plus_square.py::inter_2`` of Galaxy-ZRX/EdgeHead)
does not use the exact IoU: it recomputes the overlap in-kernel, and that
computation has two defects that change real numbers:

1. **Point-in-quadrilateral** is a winding-number test with an "on edge" shortcut
   that fires whenever the point's y equals an edge's *end* y and its x lies in
   the edge's x range, even for a slanted edge the point is not on. So a corner
   that shares its y (here: camera z) with a corner of the other box can be taken
   as inside. Two boxes with the same ``z`` and ``ry`` shifted laterally hit this:
   the kernel's test vector ``(-5.3, 12, 4, 2, 0.2)`` vs ``(-5, 12, 4, 2, 0.2)``
   (``tests/test_closer_surface.py``) gets
   IoU 0.9421 instead of the exact 0.8163.
2. The intersection buffer holds 6 points; octagonal overlaps write past it. Here
   the buffer holds 16 points, i.e. the values the kernel returns when the
   overflow corrupts nothing (on a GPU it is undefined behaviour; the kernel's G
   uses only the corner arrays).

The polygon is then built from (points of box 1 inside box 2, points of box 2
inside box 1, alternating per corner index; then the 16 edge crossings, strict
orientation tests), ordered by angle around the vertex mean (the kernel's
pseudo-angle ``x`` / ``-2 - x``), and its area summed as ``|triangle|`` fans from
the first point. Box 1 is the GT and box 2 the prediction, as in the kernel.

Differences kept small on purpose: float64 instead of float32 (the equality
shortcut depends on exact coordinates, which identical inputs produce in any
precision); points closer than 1e-9 m are merged into one vertex (coincident
boxes, e.g. a box and its half-turn, give each corner twice, and the kernel's
|triangle| fan over such rounding-dependent duplicates is not stable across
precisions); edges parallel to within 1e-12 rad give no crossing (the kernel's
strict orientation tests can pass by rounding on collinear edges and its formula
then returns a far-off point). With these two guards the result is the kernel's
value on all five test vectors of ``tests/test_closer_surface.py``; a vertex exactly at the mean is given pseudo-angle 0 (the kernel
leaves its slot uninitialised).
"""

from __future__ import annotations

import numpy as np

from cornerpoint3d.geometry.kernel_cache import kernel

_BUF = 16
_SAME = 1e-9  # metres: points closer than this are one vertex
_PARALLEL = 1e-12  # |sin| of the angle between two edges below which they count as parallel


@kernel
def _inside(px: float, py: float, c: np.ndarray) -> bool:
    """The released winding-number test, "on edge" shortcut included, of point p in quad ``c`` (4, 2)."""
    wn = 0
    on_edge = False
    for i in range(4):
        x1 = c[i, 0]
        y1 = c[i, 1]
        x2 = c[(i + 1) % 4, 0]
        y2 = c[(i + 1) % 4, 1]
        within_x = min(x1, x2) <= px <= max(x1, x2)
        if y1 <= py:
            if y2 > py and (x2 - x1) * (py - y1) > (px - x1) * (y2 - y1):
                wn += 1
            elif y2 == py and within_x:
                on_edge = True
        else:
            if y2 <= py and (x2 - x1) * (py - y1) < (px - x1) * (y2 - y1):
                wn -= 1
            elif y2 == py and within_x:
                on_edge = True
    return wn != 0 or on_edge


@kernel
def _crossing(p: np.ndarray, i: int, q: np.ndarray, j: int, out: np.ndarray) -> bool:
    """Crossing of edge i of ``p`` with edge j of ``q`` by the kernel's strict orientation tests."""
    ax, ay = p[i, 0], p[i, 1]
    bx, by = p[(i + 1) % 4, 0], p[(i + 1) % 4, 1]
    cx, cy = q[j, 0], q[j, 1]
    dx, dy = q[(j + 1) % 4, 0], q[(j + 1) % 4, 1]
    acd = (dy - ay) * (cx - ax) > (cy - ay) * (dx - ax)
    bcd = (dy - by) * (cx - bx) > (cy - by) * (dx - bx)
    if acd == bcd:
        return False
    abc = (cy - ay) * (bx - ax) > (by - ay) * (cx - ax)
    abd = (dy - ay) * (bx - ax) > (by - ay) * (dx - ax)
    if abc == abd:
        return False
    det = (by - ay) * (dx - cx) - (bx - ax) * (dy - cy)
    # (anti)parallel edges have no single crossing; rounding can still pass the orientation tests
    # above and the formula then returns a far-off point. Such pairs are skipped.
    if abs(det) <= _PARALLEL * np.hypot(bx - ax, by - ay) * np.hypot(dx - cx, dy - cy):
        return False
    ab = ax * by - bx * ay
    cd = cx * dy - dx * cy
    out[0] = (ab * (dx - cx) - (bx - ax) * cd) / det
    out[1] = (ab * (dy - cy) - (by - ay) * cd) / det
    return True


@kernel
def _add(pts: np.ndarray, n: int, x: float, y: float) -> int:
    """Append (x, y) unless the buffer is full or it repeats a point already there; the new count."""
    if n >= _BUF:
        return n
    for k in range(n):
        if abs(pts[k, 0] - x) <= _SAME and abs(pts[k, 1] - y) <= _SAME:
            return n
    pts[n, 0] = x
    pts[n, 1] = y
    return n + 1


@kernel
def released_intersection_area(g: np.ndarray, p: np.ndarray) -> float:
    """The released kernel's intersection "area" of quads ``g`` (GT) and ``p`` (prediction), (4, 2) each."""
    pts = np.empty((_BUF, 2))
    n = 0
    for i in range(4):
        if _inside(g[i, 0], g[i, 1], p):
            n = _add(pts, n, g[i, 0], g[i, 1])
        if _inside(p[i, 0], p[i, 1], g):
            n = _add(pts, n, p[i, 0], p[i, 1])
    tmp = np.empty(2)
    for i in range(4):
        for j in range(4):
            if _crossing(g, i, p, j, tmp):
                n = _add(pts, n, tmp[0], tmp[1])
    if n < 3:
        return 0.0
    mx = 0.0
    my = 0.0
    for k in range(n):
        mx += pts[k, 0]
        my += pts[k, 1]
    mx /= n
    my /= n
    key = np.zeros(n)
    for k in range(n):
        vx = pts[k, 0] - mx
        vy = pts[k, 1] - my
        d = np.sqrt(vx * vx + vy * vy)
        if d == 0.0:
            continue
        vx /= d
        vy /= d
        key[k] = -2.0 - vx if vy < 0.0 else vx
    # stable insertion sort by pseudo-angle (the kernel's order)
    for k in range(1, n):
        kk = key[k]
        px = pts[k, 0]
        py = pts[k, 1]
        j = k
        while j > 0 and key[j - 1] > kk:
            key[j] = key[j - 1]
            pts[j, 0] = pts[j - 1, 0]
            pts[j, 1] = pts[j - 1, 1]
            j -= 1
        key[j] = kk
        pts[j, 0] = px
        pts[j, 1] = py
    area = 0.0
    for k in range(n - 2):
        ax, ay = pts[0, 0], pts[0, 1]
        bx, by = pts[k + 1, 0], pts[k + 1, 1]
        cx, cy = pts[k + 2, 0], pts[k + 2, 1]
        area += abs(((ax - cx) * (by - cy) - (ay - cy) * (bx - cx)) / 2.0)
    return area


@kernel
def released_bev_iou_pair(g: np.ndarray, gl: float, gw: float, p: np.ndarray, pl: float, pw: float) -> float:
    """The released kernel's BEV IoU of a GT quad ``g`` (size gl x gw) and a prediction quad ``p``."""
    inter = released_intersection_area(g, p)
    union = gl * gw + pl * pw - inter
    return inter / union if union > 0.0 else 0.0
