"""The closer-surface gap ``G_cs`` and the similarities CS-ABS and CS-BEV.

All boxes here are **camera BEV rows** ``(x, z, l, w, ry)`` in the evaluation
frame (``geometry.frames``): origin = camera for KITTI targets, sensor for
pseudo-camera targets; ``x`` is the lateral axis. Corners are taken in the
devkit order (local ``(-l/2,-w/2), (-l/2,+w/2), (+l/2,+w/2), (+l/2,-w/2)``,
indices 0-3), as ``frames.camera_bev_corners`` returns them.

Two definitions, named explicitly (every result records which one):

``paper`` (default) - the paper's equation (CornerPoint3D, Eq. g-cs)
    Each box's four BEV vertices are sorted by distance to the origin
    (V1 nearest, V4 farthest); of the 2nd and 3rd, **V2 is the one with the
    smaller |x|**. Then::

        G = |Vp1 - Vg1| + Dist(Vp2, line(Vg1, Vg2)) + Dist(Vp3, line(Vg1, Vg3))

    with ``Dist`` the perpendicular distance to the *infinite* line through the
    two ground-truth vertices. Tie-breaks (documented, deterministic, as
    ``geometry.boxes`` does for the nearest corner): vertex distances within
    ``boxes.TIE_TOLERANCE`` (1e-6 m) count as equal and keep the corner index
    order above; when the 2nd and 3rd have |x| equal within the tolerance they
    keep their distance order. (Exactly symmetric boxes, e.g. centred on x = 0
    with ry = 0, thus give the same vertex labels to prediction and GT whatever
    the rounding.)

``released`` - the authors' released evaluation kernel, reproduced exactly
    (``rotate_iou_1_plus_square_cs.py::inter_2`` of Galaxy-ZRX/EdgeHead):

    - roles reversed: GT vertices are measured to prediction lines;
    - each box's vertices sorted ascending by squared distance with the kernel's
      exchange sort (``for i, for j > i: swap if d[i] > d[j]``);
    - the tie-break **as written**: slots 1 and 2 are swapped when
      ``x(corner 1)^2 > x(corner 2)^2`` of the *unsorted* corners 1 and 2;
    - ``d1 = min(|g1-p1|, |g1-p2|, |g1-p3|)``,
      ``d2 = min(D(g2, L(p1,p2)), D(g2, L(p3,p4)))``,
      ``d3 = min(D(g3, L(p1,p3)), D(g3, L(p2,p4)))``, infinite lines, G = d1+d2+d3.

    The original runs in float32; here everything is float64 (differences are
    rounding only). Its 3D-IoU > 0.5 match gate belongs to the AP protocol
    (``metrics``), not to G.

Similarities: ``CS-ABS = 1 / (1 + alpha G)`` and ``CS-BEV = IoU_BEV / (1 + alpha G)``
(the released code fixes alpha = 1). Under ``released``, IoU_BEV in CS-BEV is the
released kernel's own in-kernel overlap (:func:`released_bev_iou`,
``geometry.released_overlap``), which is not always the exact IoU.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from cornerpoint3d.geometry.boxes import TIE_TOLERANCE
from cornerpoint3d.geometry.kernel_cache import kernel
from cornerpoint3d.geometry.released_overlap import released_bev_iou_pair

CsDefinition = Literal["paper", "released"]
CS_DEFINITIONS = ("paper", "released")


@kernel
def camera_corners(x: float, z: float, l: float, w: float, ry: float, out: np.ndarray) -> None:
    """Devkit-order corners (4, 2) of one camera BEV box into ``out``."""
    c = np.cos(ry)
    s = np.sin(ry)
    sa = (-0.5, -0.5, 0.5, 0.5)
    sb = (-0.5, 0.5, 0.5, -0.5)
    for k in range(4):
        a = sa[k] * l
        b = sb[k] * w
        out[k, 0] = x + a * c + b * s
        out[k, 1] = z - a * s + b * c


@kernel
def _line_distance(px: float, pz: float, ax: float, az: float, bx: float, bz: float) -> float:
    """Perpendicular distance from ``p`` to the infinite line through ``a`` and ``b``."""
    ex = bx - ax
    ez = bz - az
    return abs(ex * (pz - az) - ez * (px - ax)) / np.sqrt(ex * ex + ez * ez)


@kernel
def _order_paper(c: np.ndarray, order: np.ndarray) -> None:
    """Vertex order of the paper: distance sort, then V2 = smaller |x| of slots 1 and 2.

    Distances (metres) within ``TIE_TOLERANCE`` count as equal and keep the corner
    index order; |x| within the tolerance keeps the distance order.
    """
    d = np.empty(4)
    for k in range(4):
        d[k] = np.sqrt(c[k, 0] * c[k, 0] + c[k, 1] * c[k, 1])
        order[k] = k
    # insertion sort: a vertex moves before another only if it is nearer by more than the tolerance
    for i in range(1, 4):
        j = i
        while j > 0 and d[order[j - 1]] > d[order[j]] + TIE_TOLERANCE:
            t = order[j - 1]
            order[j - 1] = order[j]
            order[j] = t
            j -= 1
    if abs(c[order[1], 0]) > abs(c[order[2], 0]) + TIE_TOLERANCE:
        t = order[1]
        order[1] = order[2]
        order[2] = t


@kernel
def _order_released(c: np.ndarray, order: np.ndarray) -> None:
    """Vertex order of the released kernel: its exchange sort and its tie-break as written."""
    d = np.empty(4)
    for k in range(4):
        d[k] = c[k, 0] ** 2 + c[k, 1] ** 2
        order[k] = k
    for i in range(4):
        for j in range(i + 1, 4):
            if d[i] > d[j]:
                t = d[i]
                d[i] = d[j]
                d[j] = t
                ti = order[i]
                order[i] = order[j]
                order[j] = ti
    # the released code compares x of the UNSORTED corners 1 and 2 (a bug, kept on purpose)
    if c[1, 0] ** 2 > c[2, 0] ** 2:
        ti = order[1]
        order[1] = order[2]
        order[2] = ti


@kernel
def gap_paper_pair(p: np.ndarray, g: np.ndarray) -> float:
    """Paper G_cs of one prediction (corners ``p`` (4,2)) against one GT (corners ``g`` (4,2))."""
    op = np.empty(4, np.int64)
    og = np.empty(4, np.int64)
    _order_paper(p, op)
    _order_paper(g, og)
    p1, p2, p3 = op[0], op[1], op[2]
    g1, g2, g3 = og[0], og[1], og[2]
    d1 = np.sqrt((p[p1, 0] - g[g1, 0]) ** 2 + (p[p1, 1] - g[g1, 1]) ** 2)
    d2 = _line_distance(p[p2, 0], p[p2, 1], g[g1, 0], g[g1, 1], g[g2, 0], g[g2, 1])
    d3 = _line_distance(p[p3, 0], p[p3, 1], g[g1, 0], g[g1, 1], g[g3, 0], g[g3, 1])
    return d1 + d2 + d3


@kernel
def gap_released_pair(p: np.ndarray, g: np.ndarray) -> float:
    """Released-code G_cs of one prediction (corners ``p``) against one GT (corners ``g``)."""
    op = np.empty(4, np.int64)
    og = np.empty(4, np.int64)
    _order_released(g, og)  # corners1 in the kernel = GT
    _order_released(p, op)  # corners2 = prediction
    g1x, g1z = g[og[0], 0], g[og[0], 1]
    g2x, g2z = g[og[1], 0], g[og[1], 1]
    g3x, g3z = g[og[2], 0], g[og[2], 1]
    px = np.empty(4)
    pz = np.empty(4)
    for k in range(4):
        px[k] = p[op[k], 0]
        pz[k] = p[op[k], 1]
    d1 = min(np.sqrt((g1x - px[0]) ** 2 + (g1z - pz[0]) ** 2),
             np.sqrt((g1x - px[1]) ** 2 + (g1z - pz[1]) ** 2),
             np.sqrt((g1x - px[2]) ** 2 + (g1z - pz[2]) ** 2))
    d2 = min(_line_distance(g2x, g2z, px[0], pz[0], px[1], pz[1]),
             _line_distance(g2x, g2z, px[2], pz[2], px[3], pz[3]))
    d3 = min(_line_distance(g3x, g3z, px[0], pz[0], px[2], pz[2]),
             _line_distance(g3x, g3z, px[1], pz[1], px[3], pz[3]))
    return d1 + d2 + d3


@kernel
def gap_pair(px: float, pz: float, pl: float, pw: float, pry: float,
             gx: float, gz: float, gl: float, gw: float, gry: float,
             released: bool, cp: np.ndarray, cg: np.ndarray) -> float:
    """G_cs of one prediction and one GT given as camera BEV parameters (scratch ``cp``, ``cg`` (4,2))."""
    camera_corners(px, pz, pl, pw, pry, cp)
    camera_corners(gx, gz, gl, gw, gry, cg)
    if released:
        return gap_released_pair(cp, cg)
    return gap_paper_pair(cp, cg)


@kernel
def _pairwise_gap(pred: np.ndarray, gt: np.ndarray, released: bool) -> np.ndarray:
    n = pred.shape[0]
    m = gt.shape[0]
    out = np.empty((n, m))
    cp = np.empty((4, 2))
    cg = np.empty((4, 2))
    for i in range(n):
        for j in range(m):
            out[i, j] = gap_pair(pred[i, 0], pred[i, 1], pred[i, 2], pred[i, 3], pred[i, 4],
                                 gt[j, 0], gt[j, 1], gt[j, 2], gt[j, 3], gt[j, 4], released, cp, cg)
    return out


def check_definition(definition: str) -> bool:
    """``True`` for ``released``, ``False`` for ``paper``; ValueError otherwise."""
    if definition not in CS_DEFINITIONS:
        raise ValueError(f"cs definition must be one of {CS_DEFINITIONS}, got {definition!r}")
    return definition == "released"


def _bev_rows(boxes: np.ndarray, what: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(boxes, dtype=np.float64))
    if arr.ndim == 1 and arr.size == 5:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 5:
        raise ValueError(f"{what} must have shape (N, 5) = (x, z, l, w, ry), got {arr.shape}")
    return arr


def closer_surface_gap(pred: np.ndarray, gt: np.ndarray, definition: CsDefinition = "paper") -> np.ndarray:
    """Pairwise G_cs ``(N, M)`` in metres of predictions (N, 5) against GT (M, 5), camera BEV rows."""
    released = check_definition(definition)
    return _pairwise_gap(_bev_rows(pred, "pred"), _bev_rows(gt, "gt"), released)


@kernel
def _pairwise_released_iou(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    n = pred.shape[0]
    m = gt.shape[0]
    out = np.zeros((n, m))
    cp = np.empty((4, 2))
    cg = np.empty((4, 2))
    for i in range(n):
        camera_corners(pred[i, 0], pred[i, 1], pred[i, 2], pred[i, 3], pred[i, 4], cp)
        for j in range(m):
            camera_corners(gt[j, 0], gt[j, 1], gt[j, 2], gt[j, 3], gt[j, 4], cg)
            out[i, j] = released_bev_iou_pair(cg, gt[j, 2], gt[j, 3], cp, pred[i, 2], pred[i, 3])
    return out


def released_bev_iou(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Pairwise ``(N, M)`` BEV IoU as the released CS-BEV kernel computes it (see ``released_overlap``).

    Used for CS-BEV under the ``released`` definition; it differs from the exact
    :func:`geometry.iou.bev_iou` where the kernel's point-in-polygon shortcut misfires.
    """
    return _pairwise_released_iou(_bev_rows(pred, "pred"), _bev_rows(gt, "gt"))


def cs_abs(gap: np.ndarray, alpha: float = 1.0) -> np.ndarray:
    """CS-ABS similarity ``1 / (1 + alpha G)`` (any shape)."""
    return 1.0 / (1.0 + alpha * np.asarray(gap, dtype=np.float64))


def cs_bev(iou_bev: np.ndarray, gap: np.ndarray, alpha: float = 1.0) -> np.ndarray:
    """CS-BEV similarity ``IoU_BEV / (1 + alpha G)`` (broadcasting shapes)."""
    return np.asarray(iou_bev, dtype=np.float64) / (1.0 + alpha * np.asarray(gap, dtype=np.float64))
