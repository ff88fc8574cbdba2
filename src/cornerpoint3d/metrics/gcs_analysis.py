"""G_cs analysis: the gap of matched pairs and the paper's proportion-difference curve.

Matching for the distribution (the paper does not specify one; this is ours):
for every ground-truth object of the class (case-insensitive name match; no
neighbour classes, no DontCare, no difficulty filter), the detection of the
same class in the same frame with score >= ``min_score`` and the highest BEV
IoU is its match if that IoU exceeds ``iou_gate`` (default 0.5). At such an
IoU one detection cannot serve two GTs in practice, so no exclusivity is
enforced. The pair's G_cs is computed with the chosen definition.

Proportion difference (paper, Sec. "G_cs analysis"): the interval ``I``
(default [0, 2] m) is cut into ``bins`` equal sub-intervals; ``P_X^i`` is the
share of run X's matched gaps falling in sub-interval ``i``, normalised by the
number of gaps inside ``I`` (``normalize="interval"``, default) or by all
matched gaps (``normalize="all"``). ``Diff_AB(i) = P_B^i - P_A^i``: positive
on the left and negative on the right means B places the closer surfaces better.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

from cornerpoint3d.geometry.closer_surface import check_definition
from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.similarity import compute_pair_tables


@dataclass
class MatchedGaps:
    """G_cs of matched pairs of one result set (K pairs).

    Attributes:
        gap: (K,) G_cs in metres.
        iou_bev: (K,) BEV IoU of the pair.
        gt_range: (K,) BEV range of the GT from the origin (metres).
        num_gt: GT objects of the class considered.
        gt_index, det_index: (K,) int64 rows of the pair in ``frames.gt`` / ``frames.det``
            (``metrics.pair_errors`` reads the boxes there).
    """

    gap: np.ndarray
    iou_bev: np.ndarray
    gt_range: np.ndarray
    num_gt: int
    gt_index: np.ndarray
    det_index: np.ndarray


def matched_gaps(frames: FrameSet, cls: str = "Car", cs_definition: str = "paper", iou_gate: float = 0.5,
                 min_score: float = 0.0) -> MatchedGaps:
    """Best-BEV-IoU matches (see the module doc) and their G_cs."""
    check_definition(cs_definition)
    gt, det = frames.gt, frames.det
    tables = compute_pair_tables(det.start, det.boxes, gt.start, gt.boxes, ("bev", "cs_abs"), cs_definition)
    gt_ok = gt.name_lower == cls.lower()
    det_ok = (det.name_lower == cls.lower()) & (det.score >= min_score)
    gaps: List[float] = []
    ious: List[float] = []
    ranges: List[float] = []
    gt_rows: List[int] = []
    det_rows: List[int] = []
    iou = tables.sim["bev"]
    for f in range(gt.num_frames):
        g0, g1 = gt.start[f], gt.start[f + 1]
        d0, d1 = det.start[f], det.start[f + 1]
        if g1 == g0 or d1 == d0:
            continue
        ng = g1 - g0
        block = iou[tables.pair_start[f]:tables.pair_start[f + 1]].reshape(d1 - d0, ng)
        gblock = tables.gap[tables.pair_start[f]:tables.pair_start[f + 1]].reshape(d1 - d0, ng)
        block = np.where(det_ok[d0:d1, None], block, -1.0)
        for j in np.nonzero(gt_ok[g0:g1])[0]:
            d = int(np.argmax(block[:, j]))
            if block[d, j] > iou_gate:
                gaps.append(gblock[d, j])
                ious.append(block[d, j])
                ranges.append(float(np.hypot(gt.boxes[g0 + j, 0], gt.boxes[g0 + j, 2])))
                gt_rows.append(g0 + j)
                det_rows.append(d0 + d)
    return MatchedGaps(np.asarray(gaps, dtype=np.float64), np.asarray(ious, dtype=np.float64),
                       np.asarray(ranges, dtype=np.float64), int(np.count_nonzero(gt_ok)),
                       np.asarray(gt_rows, dtype=np.int64), np.asarray(det_rows, dtype=np.int64))


@dataclass
class ProportionDifference:
    """``Diff_AB`` over the sub-intervals of ``I`` (B bins).

    Attributes:
        edges: (B+1,) bin edges in metres.
        p_a, p_b: (B,) proportions of run A and B.
        diff: (B,) ``p_b - p_a``.
        n_a, n_b: matched pairs of A and B; ``outside_a``, ``outside_b``: how many lie outside I.
    """

    edges: np.ndarray
    p_a: np.ndarray
    p_b: np.ndarray
    diff: np.ndarray
    n_a: int
    n_b: int
    outside_a: int
    outside_b: int
    normalize: str

    def to_json(self) -> dict:
        return {"edges": self.edges.tolist(), "p_a": self.p_a.tolist(), "p_b": self.p_b.tolist(),
                "diff": self.diff.tolist(), "n_a": self.n_a, "n_b": self.n_b,
                "outside_a": self.outside_a, "outside_b": self.outside_b, "normalize": self.normalize}

    @classmethod
    def from_json(cls, data: dict) -> "ProportionDifference":
        """The inverse of :meth:`to_json` (e.g. from a study's ``report.json``)."""
        arrays = {k: np.asarray(data[k], dtype=np.float64) for k in ("edges", "p_a", "p_b", "diff")}
        return cls(**arrays, n_a=int(data["n_a"]), n_b=int(data["n_b"]), outside_a=int(data["outside_a"]),
                   outside_b=int(data["outside_b"]), normalize=str(data["normalize"]))


def _proportions(gaps: np.ndarray, edges: np.ndarray, normalize: str) -> Tuple[np.ndarray, int]:
    counts, _ = np.histogram(gaps, bins=edges)
    inside = (gaps >= edges[0]) & (gaps <= edges[-1])
    outside = int(np.count_nonzero(~inside))
    denom = counts.sum() if normalize == "interval" else len(gaps)
    return (counts / denom if denom > 0 else np.zeros(len(counts))), outside


def proportion_difference(gaps_a: np.ndarray, gaps_b: np.ndarray, bins: int = 20,
                          interval: Tuple[float, float] = (0.0, 2.0),
                          normalize: str = "interval") -> ProportionDifference:
    """``Diff_AB(i) = P_B^i - P_A^i`` over ``bins`` equal sub-intervals of ``interval``."""
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    lo, hi = float(interval[0]), float(interval[1])
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ValueError(f"interval must be finite with hi > lo, got {interval}")
    if normalize not in ("interval", "all"):
        raise ValueError(f"normalize must be 'interval' or 'all', got {normalize!r}")
    edges = np.linspace(lo, hi, bins + 1)
    gaps_a = np.asarray(gaps_a, dtype=np.float64)
    gaps_b = np.asarray(gaps_b, dtype=np.float64)
    p_a, out_a = _proportions(gaps_a, edges, normalize)
    p_b, out_b = _proportions(gaps_b, edges, normalize)
    return ProportionDifference(edges, p_a, p_b, p_b - p_a, len(gaps_a), len(gaps_b), out_a, out_b, normalize)
