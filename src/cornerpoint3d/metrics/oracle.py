"""Where a detector loses AP: give each matched detection one part of its label and evaluate again.

An AP says how good the boxes are, not which part of them is wrong. This module answers the
question the usual way: every detection matched to a label (the best BEV IoU above a gate, as
:func:`cornerpoint3d.metrics.gcs_analysis.matched_gaps`) takes the label's BEV centre, its
elevation, its size or its heading, one part at a time, and the set is evaluated again. What
AP a part buys is what the detector loses through it; what is still missing with every part
replaced is lost to ranking (scores), false positives and labels no detection came near. The
ceiling is the labels themselves as detections (:func:`labels_as_detections`): on a small set
it is far below 100, since the KITTI devkit's R40 samples the recall at 40 points and a set of
N < 41 labels fills at most N of them (19 labels: a perfect detector scores 45.0).

    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.loading import load_frameset
    from cornerpoint3d.metrics.oracle import oracle_aps
    frames = load_frameset("runs/x/ground_truth", "runs/x/predictions")
    oracle_aps(frames, EvalConfig(classes=("Car",), metrics=("bev", "3d")))

Parts (camera evaluation boxes ``(x, y, z, l, h, w, ry)``, ``metrics.frameset``):
``bev_centre`` = ``x, z``, ``elevation`` = ``y`` (the bottom's height), ``size`` = ``l, h, w``,
``heading`` = ``ry``; ``all`` replaces them all (a matched detection becomes its label, its
score kept). Pure functions of a :class:`~cornerpoint3d.metrics.frameset.FrameSet`; nothing is
read or written.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, Optional, Tuple

import numpy as np

from cornerpoint3d.metrics.config import EvalConfig
from cornerpoint3d.metrics.evaluate import evaluate_frameset
from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.gcs_analysis import MatchedGaps, matched_gaps

#: the camera-box columns of each part
PARTS: Dict[str, Tuple[int, ...]] = {"bev_centre": (0, 2), "elevation": (1,), "size": (3, 4, 5), "heading": (6,),
                                     "all": tuple(range(7))}

#: the default match gate: looser than AP's 0.7 so that the boxes a part would rescue are in
DEFAULT_GATE = 0.3


def _aps(frames: FrameSet, config: EvalConfig, cls: str, level: str, sampling: str) -> Dict[str, float]:
    """AP of ``cls`` at ``level`` per metric of ``config``."""
    res = evaluate_frameset(frames, config)
    return {m: round(float(res.ap[cls][m][sampling][level]), 4) for m in config.metrics}


def with_label_part(frames: FrameSet, matched: MatchedGaps, part: str) -> FrameSet:
    """``frames`` with the ``part`` columns of every matched detection set to its label's."""
    if part not in PARTS:
        raise ValueError(f"part must be one of {', '.join(PARTS)}, got {part!r}")
    cols = list(PARTS[part])
    boxes = frames.det.boxes.copy()
    rows = np.asarray(matched.det_index, dtype=np.int64)
    boxes[np.ix_(rows, cols)] = frames.gt.boxes[np.ix_(np.asarray(matched.gt_index, dtype=np.int64), cols)]
    return dataclasses.replace(frames, det=dataclasses.replace(frames.det, boxes=boxes))


def oracle_framesets(frames: FrameSet, cls: str = "Car", cs_definition: str = "paper",
                     gate: float = DEFAULT_GATE) -> Tuple[Dict[str, FrameSet], int]:
    """``({variant: frames}, matched)``: ``as_detected`` (``frames`` itself) and, for every key of
    :data:`PARTS`, ``frames`` with that part of each detection of ``cls`` matched to a label (BEV
    IoU > ``gate``) replaced by its label's; ``matched`` counts those detections. The variants
    cover the same frames in the same order, so any two compare paired (``metrics.bootstrap``)."""
    matched = matched_gaps(frames, cls=cls, cs_definition=cs_definition, iou_gate=gate)
    variants = {"as_detected": frames}
    variants.update({p: with_label_part(frames, matched, p) for p in PARTS})
    return variants, int(len(matched.det_index))


def oracle_aps(frames: FrameSet, config: EvalConfig, cls: str = "Car", level: str = "moderate",
               sampling: str = "R40", gate: float = DEFAULT_GATE) -> Dict[str, object]:
    """AP of ``cls`` at ``level`` as detected and with each part of the matched detections replaced.

    Returns ``{"matched": K, "labels": N, "gate": gate, "ap": {variant: {metric: AP}}}`` with
    the variants of :func:`oracle_framesets`; ``labels`` counts the labels of ``cls`` (every
    difficulty) and ``matched`` those a detection matched (BEV IoU > ``gate``).
    """
    variants, matched = oracle_framesets(frames, cls, config.cs_definition, gate)
    ap = {name: _aps(fs, config, cls, level, sampling) for name, fs in variants.items()}
    labels = int(np.sum(frames.gt.name_lower == cls.lower()))
    return {"matched": matched, "labels": labels, "gate": gate, "ap": ap}


def labels_as_detections(frames: FrameSet, cls: str = "Car", keep: Optional[np.ndarray] = None) -> FrameSet:
    """``frames`` whose detections are its labels of ``cls`` (those where ``keep``, a bool per
    label row, is true), each scoring 1: a perfect detector (within what ``keep`` allows)."""
    gt = frames.gt
    mask = gt.name_lower == cls.lower()
    if keep is not None:
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != mask.shape:
            raise ValueError(f"keep needs one entry per label row ({mask.shape[0]}), got {keep.shape}")
        mask &= keep
    rows = np.flatnonzero(mask)
    frame_of = np.searchsorted(gt.start, rows, side="right") - 1
    start = np.searchsorted(frame_of, np.arange(gt.num_frames + 1)).astype(np.int64)
    per_row = {f.name: getattr(gt, f.name)[rows] for f in dataclasses.fields(gt)
               if f.name != "start" and isinstance(getattr(gt, f.name), np.ndarray)}
    per_row["score"] = np.ones(len(rows))
    return dataclasses.replace(frames, det=dataclasses.replace(gt, start=start, **per_row))


def ceiling_aps(frames: FrameSet, config: EvalConfig, cls: str = "Car", level: str = "moderate",
                sampling: str = "R40", keep: Optional[np.ndarray] = None) -> Dict[str, float]:
    """AP per metric of the perfect detector :func:`labels_as_detections` (the most a detector
    can reach on ``frames``, e.g. with ``keep`` the labels inside its range)."""
    return _aps(labels_as_detections(frames, cls, keep), config, cls, level, sampling)
