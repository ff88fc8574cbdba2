"""Predicted against labelled object sizes on a target: does a detector read sizes or recall its source?

A detector trained on Waymo's big vehicles and tested on KITTI's small cars may
keep predicting the source's mean size; the cross-domain AP then falls whatever
its localisation. :func:`matched_sizes` pairs each labelled object with the
highest-scoring detection that overlaps it (BEV IoU >= ``min_iou``, greedy in
score order, each detection used once) and returns both sizes;
:func:`size_gap_summary` reduces them to the figures a report quotes: mean and
spread of length and width for labels and predictions, their mean difference,
and the correlation between labelled and predicted size (about 0 when the
detector predicts a constant size).

Boxes are KITTI camera boxes ``(x, y, z, l, h, w, ry)`` (``KittiObjects.camera_boxes``).
"""

from __future__ import annotations

from typing import Dict, Iterable, Sequence, Tuple

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.geometry.frames import camera_bev_boxes
from cornerpoint3d.geometry.iou import bev_iou
from cornerpoint3d.metrics.greedy_match import greedy_matches

#: Camera-box columns of length, height and width.
_L, _H, _W = 3, 4, 5


def matched_sizes(gts: Iterable[KittiObjects], dets: Iterable[KittiObjects], gt_classes: Sequence[str],
                  det_class: str, min_iou: float = 0.25, min_score: float = 0.3) -> Tuple[np.ndarray, np.ndarray]:
    """Sizes ``(K, 3)`` ``(l, w, h)`` of the matched labels and of their detections, over all frames.

    Args:
        gts, dets: per-frame label and detection rows, in the same frame order.
        gt_classes: label names that count as the class (e.g. ``("Car",)``).
        det_class: the detections' class name.
        min_iou: BEV IoU a pair needs.
        min_score: detections below this score are ignored.
    """
    gt_rows, det_rows = [], []
    for gt, det in zip(gts, dets):
        g = gt.select(np.isin(gt.name.astype(str), list(gt_classes))).camera_boxes()
        keep = (det.name.astype(str) == det_class) & (np.asarray(det.score) >= min_score)
        d_obj = det.select(keep)
        d = d_obj.camera_boxes()
        if not len(g) or not len(d):
            continue
        matched = greedy_matches(bev_iou(camera_bev_boxes(d), camera_bev_boxes(g)), d_obj.score, min_iou)
        for i in np.argsort(-np.asarray(d_obj.score), kind="stable"):
            if matched[i] >= 0:
                gt_rows.append(g[matched[i], [_L, _W, _H]])
                det_rows.append(d[i, [_L, _W, _H]])
    shape = (-1, 3)
    return np.asarray(gt_rows, dtype=np.float64).reshape(shape), np.asarray(det_rows, dtype=np.float64).reshape(shape)


def size_gap_summary(gt_sizes: np.ndarray, det_sizes: np.ndarray) -> Dict[str, object]:
    """``{"pairs", "label": {l, w, h: {mean, std}}, "predicted": ..., "mean_difference", "correlation"}``."""
    out: Dict[str, object] = {"pairs": int(len(gt_sizes))}
    if not len(gt_sizes):
        return out
    dims = "lwh"
    stats = lambda a: {d: {"mean": round(float(a[:, k].mean()), 4), "std": round(float(a[:, k].std()), 4)}
                       for k, d in enumerate(dims)}
    out["label"] = stats(gt_sizes)
    out["predicted"] = stats(det_sizes)
    out["mean_difference"] = {d: round(float((det_sizes[:, k] - gt_sizes[:, k]).mean()), 4)
                              for k, d in enumerate(dims)}
    corr = {}
    for k, d in enumerate(dims):
        ok = gt_sizes[:, k].std() > 0 and det_sizes[:, k].std() > 0 and len(gt_sizes) > 2
        corr[d] = round(float(np.corrcoef(gt_sizes[:, k], det_sizes[:, k])[0, 1]), 4) if ok else None
    out["correlation"] = corr
    return out
