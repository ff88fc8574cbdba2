"""One-to-one greedy matching of detections to labels, in score order.

Detections are taken from the highest score down (ties in their given order); each takes
the free label it overlaps most, provided the overlap reaches ``min_iou``, and that label
is then used. This is the simple matching of a recall count or a size comparison, not the
KITTI devkit's (``metrics.matching``, which walks the labels and applies difficulties,
ignored classes and DontCare areas).
"""

from __future__ import annotations

import numpy as np


def greedy_matches(iou: np.ndarray, scores: np.ndarray, min_iou: float) -> np.ndarray:
    """``(K,)`` int64: the label each detection matched, or -1.

    Args:
        iou: ``(K, L)`` overlap of each detection with each label (e.g. BEV IoU).
        scores: ``(K,)`` detection scores; higher scores choose first.
        min_iou: the overlap a match needs (``>=``).
    """
    iou = np.asarray(iou, dtype=np.float64)
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if iou.ndim != 2 or iou.shape[0] != len(scores):
        raise ValueError(f"iou must be (K, L) with K = {len(scores)} scores, got {iou.shape}")
    matched = np.full(len(scores), -1, dtype=np.int64)
    if iou.shape[1] == 0:
        return matched
    free = np.ones(iou.shape[1], dtype=bool)
    for i in np.argsort(-scores, kind="stable"):
        cand = np.where(free & (iou[i] >= min_iou), iou[i], -1.0)
        j = int(np.argmax(cand))
        if cand[j] < 0:
            continue
        free[j] = False
        matched[i] = j
    return matched


__all__ = ["greedy_matches"]
