"""Per-frame detection x ground-truth similarity tables for every metric.

For frame ``f`` with ``nd`` detections and ``ng`` ground-truth rows (DontCare
included), the pairs are stored detection-major at
``pair_start[f] + d * ng + g``. One numba pass computes, for every pair, the
exact BEV intersection area, the vertical overlap and the closer-surface gap,
and from them:

==========  =====================================  ===============================
metric      similarity (``> threshold`` matches)   DontCare overlap (devkit rule)
==========  =====================================  ===============================
``bev``     BEV IoU                                BEV intersection / det area
``3d``      3D IoU                                 3D intersection / det volume
``cs_bev``  BEV IoU (*) / (1 + alpha G)           none (not suppressed)
``cs_abs``  1 / (1 + alpha G)                      none (not suppressed)
==========  =====================================  ===============================

(*) under ``released``, the released kernel's own BEV overlap
(``geometry.released_overlap``) in place of the exact IoU, as that code does.

DontCare rows keep the devkit's arithmetic: their placeholder sizes (-1) are
used as written for the height (the devkit's ``box3DOverlap``), and ``|l|, |w|``
for the BEV polygon (a -1 x -1 square is the same polygon as 1 x 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Iterable, Optional

import numpy as np

from cornerpoint3d.geometry.closer_surface import camera_corners, check_definition, gap_pair
from cornerpoint3d.geometry.iou import rect_intersection_area
from cornerpoint3d.geometry.kernel_cache import kernel
from cornerpoint3d.geometry.released_overlap import released_bev_iou_pair

METRICS = ("bev", "3d", "cs_bev", "cs_abs")


@kernel
def _pair_tables(det_start, det_boxes, gt_start, gt_boxes, gt_dontcare, pair_start, released, need_gap,
                 gap_cap, need_released_iou):
    """Per pair: BEV IoU, 3D IoU, DontCare overlaps (BEV, 3D; det-area based) and G_cs.

    G_cs is set to ``inf`` where it provably exceeds ``gap_cap``: both G definitions are at least
    the distance between two vertices, one of each box, which is at least the centre distance
    minus both half-diagonals. Against DontCare rows the IoUs and G are 0.
    """
    n_pairs = pair_start[-1]
    iou_bev = np.zeros(n_pairs)
    iou_3d = np.zeros(n_pairs)
    dc_bev = np.zeros(n_pairs)
    dc_3d = np.zeros(n_pairs)
    gap = np.zeros(n_pairs)
    iou_rel = np.zeros(n_pairs if need_released_iou else 0)
    ca = np.empty((4, 2))
    cb = np.empty((4, 2))
    for f in range(len(det_start) - 1):
        d0 = det_start[f]
        d1 = det_start[f + 1]
        g0 = gt_start[f]
        g1 = gt_start[f + 1]
        ng = g1 - g0
        base = pair_start[f]
        for d in range(d0, d1):
            dx, dy, dz, dl, dh, dw, dr = (det_boxes[d, 0], det_boxes[d, 1], det_boxes[d, 2], det_boxes[d, 3],
                                          det_boxes[d, 4], det_boxes[d, 5], det_boxes[d, 6])
            d_area = abs(dl * dw)
            d_vol = dl * dh * dw
            d_rad = 0.5 * np.sqrt(dl * dl + dw * dw)
            for g in range(g0, g1):
                k = base + (d - d0) * ng + (g - g0)
                gx, gy, gz, gl, gh, gw, gr = (gt_boxes[g, 0], gt_boxes[g, 1], gt_boxes[g, 2], gt_boxes[g, 3],
                                              gt_boxes[g, 4], gt_boxes[g, 5], gt_boxes[g, 6])
                # camera rows are LiDAR-formula rows with the angle negated
                inter = rect_intersection_area(dx, dz, dl, dw, -dr, gx, gz, gl, gw, -gr, ca, cb)
                # camera y points down and y is the bottom: a box spans [y - h, y]
                hov = max(min(dy, gy) - max(dy - dh, gy - gh), 0.0)
                inter_vol = inter * hov
                if gt_dontcare[g]:
                    if d_area > 0.0:
                        dc_bev[k] = inter / d_area
                    if d_vol > 0.0:
                        dc_3d[k] = inter_vol / d_vol
                    continue
                if inter > 0.0:
                    iou_bev[k] = inter / (d_area + abs(gl * gw) - inter)
                    iou_3d[k] = inter_vol / (d_vol + gl * gh * gw - inter_vol)
                centre_dist = np.hypot(dx - gx, dz - gz)
                g_rad = 0.5 * np.sqrt(gl * gl + gw * gw)
                if need_gap:
                    if centre_dist - d_rad - g_rad > gap_cap:
                        gap[k] = np.inf
                    else:
                        gap[k] = gap_pair(dx, dz, dl, dw, dr, gx, gz, gl, gw, gr, released, ca, cb)
                # the released kernel's own overlap can misfire near (not only inside) the other box;
                # 1.5x the circle bound covers every point its shortcut can take as inside
                if need_released_iou and centre_dist < 1.5 * (d_rad + g_rad):
                    camera_corners(dx, dz, dl, dw, dr, ca)
                    camera_corners(gx, gz, gl, gw, gr, cb)
                    iou_rel[k] = released_bev_iou_pair(cb, gl, gw, ca, dl, dw)
    return iou_bev, iou_3d, dc_bev, dc_3d, gap, iou_rel


@dataclass
class PairTables:
    """Similarity tables of all (detection, GT) pairs of a frame set (P pairs).

    Attributes:
        pair_start: (F+1,) int64 offsets of each frame's pairs.
        sim: metric -> (P,) similarity used for matching.
        dontcare: metric -> (P,) overlap used for DontCare suppression, or absent.
        iou_3d: (P,) 3D IoU (the ``released`` CS match gate).
        gap: (P,) G_cs in metres (zeros if no CS metric was asked for; ``inf`` where it
            provably exceeds the ``gap_cap`` of :func:`compute_pair_tables`; 0 against DontCare).
    """

    pair_start: np.ndarray
    sim: Dict[str, np.ndarray]
    dontcare: Dict[str, np.ndarray]
    iou_3d: np.ndarray
    gap: np.ndarray


def pair_index(det_start: np.ndarray, gt_start: np.ndarray) -> np.ndarray:
    """Offsets (F+1,) of each frame's det-major pair block."""
    n = np.diff(det_start) * np.diff(gt_start)
    out = np.zeros(len(n) + 1, dtype=np.int64)
    np.cumsum(n, out=out[1:])
    return out


def compute_pair_tables(det_start: np.ndarray, det_boxes: np.ndarray, gt_start: np.ndarray,
                        gt_boxes: np.ndarray, metrics=METRICS, cs_definition: str = "paper",
                        alpha: float = 1.0, gt_is_dontcare: Optional[np.ndarray] = None,
                        gap_cap: float = np.inf) -> PairTables:
    """Similarity tables for ``metrics`` over all frames (boxes are camera rows (N, 7)).

    ``gap_cap``: G_cs values above it may be stored as ``inf`` (a pure speed-up: pass the largest
    G that could still pass a CS threshold; see :func:`gap_cap_for`).
    """
    released = check_definition(cs_definition)
    pair_start = pair_index(det_start, gt_start)
    need_gap = any(m in ("cs_bev", "cs_abs") for m in metrics)
    if gt_is_dontcare is None:
        gt_is_dontcare = np.zeros(len(gt_boxes), dtype=np.bool_)
    need_released_iou = released and "cs_bev" in metrics
    iou_bev, iou3, dc_bev, dc_3d, gap, iou_rel = _pair_tables(
        det_start, np.ascontiguousarray(det_boxes, dtype=np.float64), gt_start,
        np.ascontiguousarray(gt_boxes, dtype=np.float64), np.ascontiguousarray(gt_is_dontcare, dtype=np.bool_),
        pair_start, released, need_gap, float(gap_cap), need_released_iou)
    sim: Dict[str, np.ndarray] = {}
    dontcare: Dict[str, np.ndarray] = {}
    for m in metrics:
        if m == "bev":
            sim[m], dontcare[m] = iou_bev, dc_bev
        elif m == "3d":
            sim[m], dontcare[m] = iou3, dc_3d
        elif m == "cs_bev":
            # released: the kernel's own in-kernel overlap (geometry.released_overlap), as its CS-BEV uses
            sim[m] = (iou_rel if need_released_iou else iou_bev) / (1.0 + alpha * gap)
        elif m == "cs_abs":
            sim[m] = 1.0 / (1.0 + alpha * gap)
        else:
            raise ValueError(f"unknown metric {m!r}; known: {METRICS}")
    return PairTables(pair_start=pair_start, sim=sim, dontcare=dontcare, iou_3d=iou3, gap=gap)


def gap_cap_for(thresholds: Iterable[float], alpha: float) -> float:
    """The largest G_cs that can pass any of the CS ``thresholds`` (``inf`` when unbounded).

    CS-ABS > t needs G < (1/t - 1)/alpha; CS-BEV = IoU/(1 + alpha G) > t needs the same or less.
    """
    caps = [np.inf if (t <= 0.0 or alpha <= 0.0) else (1.0 / t - 1.0) / alpha for t in thresholds]
    return max(caps) if caps else np.inf
