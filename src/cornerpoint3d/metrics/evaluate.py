"""The typed evaluation API: ``evaluate_frames`` (in memory) and ``evaluate_kitti`` (directories).

AP values are percentages. ``EvalResult.to_json()`` has the shape::

    {"protocol": "kitti", "cs_definition": "paper", "alpha": 1.0,
     "results": {"Car": {"bev": {"R40": {"easy": x, "moderate": x, "hard": x},
                                 "R11": {...}}, "3d": {...}, "cs_bev": {...}, "cs_abs": {...}}},
     "thresholds": {"Car": {"bev": 0.7, ...}}, "cs_match_gate_3d_iou": null,
     "num_frames": F, "num_gt": {"Car": {"easy": n, ...}}}

with ``overall``, ``0-30m``, ``30-50m``, ``50m+`` in place of the difficulties
for the overall protocol.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Union

import numpy as np

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.metrics.config import CS_METRICS, EvalConfig
from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.loading import load_frameset
from cornerpoint3d.metrics.matching import ap_r11, ap_r40, build_candidates, precision_curve
from cornerpoint3d.metrics.protocols import (
    KITTI_DIFFICULTIES, OVERALL_BANDS, is_dontcare, kitti_flags, overall_flags,
)
from cornerpoint3d.metrics.similarity import compute_pair_tables, gap_cap_for

PathLike = Union[str, Path]


@dataclass
class EvalResult:
    """AP of every class x metric x recall sampling x level.

    Attributes:
        ap: ``ap[cls][metric]["R40" | "R11"][level]`` in percent.
        precision: ``precision[cls][metric][level]`` the 41-point curve (41,).
        num_gt: ``num_gt[cls][level]`` valid GT count.
        thresholds: ``thresholds[cls][metric]`` match threshold used.
    """

    protocol: str
    cs_definition: str
    alpha: float
    levels: List[str]
    ap: Dict[str, Dict[str, Dict[str, Dict[str, float]]]]
    precision: Dict[str, Dict[str, Dict[str, np.ndarray]]]
    num_gt: Dict[str, Dict[str, int]]
    thresholds: Dict[str, Dict[str, float]]
    cs_gate_3d_iou: Optional[float]
    num_frames: int
    frame_ids: List[str] = field(default_factory=list, repr=False)

    def to_json(self) -> dict:
        return {
            "protocol": self.protocol,
            "cs_definition": self.cs_definition,
            "alpha": self.alpha,
            "results": {c: {m: {s: dict(v) for s, v in by_s.items()} for m, by_s in by_m.items()}
                        for c, by_m in self.ap.items()},
            "thresholds": self.thresholds,
            "cs_match_gate_3d_iou": self.cs_gate_3d_iou,
            "num_frames": self.num_frames,
            "num_gt": self.num_gt,
        }


@dataclass
class PreparedEvaluation:
    """Everything AP needs of a :class:`FrameSet` under a config, before the precision curves:
    the flat frame layout, the match candidates per (class, metric) and the protocol flags per
    (class, level). :func:`evaluate_frameset` runs the curves over it; ``metrics.bootstrap``
    runs them over resampled frames of it.

    Attributes:
        gt_start, det_start: ``(F + 1,)`` row offsets of each frame.
        dontcare: ``(G,)`` which GT rows are DontCare areas.
        score: ``(D,)`` detection scores.
        candidates: ``candidates[(cls, metric)]`` = ``(cand_start, cand_det, cand_sim, dc_start, dc_det)``.
        flags: ``flags[(cls, level)]`` = ``(ignored_gt (G,), ignored_det (D,))``.
        levels, thresholds, gate: as in :class:`EvalResult`.
    """

    config: EvalConfig
    gt_start: np.ndarray
    det_start: np.ndarray
    dontcare: np.ndarray
    score: np.ndarray
    candidates: Dict[tuple, tuple]
    flags: Dict[tuple, tuple]
    levels: List[str]
    thresholds: Dict[str, Dict[str, float]]
    gate: Optional[float]
    frame_ids: List[str]


def prepare_evaluation(frames: FrameSet, config: EvalConfig) -> PreparedEvaluation:
    """Similarity tables -> match candidates and protocol flags of ``frames`` under ``config``."""
    gt, det = frames.gt, frames.det
    dontcare = is_dontcare(gt)
    cs_thresholds = [config.thresholds.get(m, c) for m in config.metrics if m in CS_METRICS
                     for c in config.classes]
    tables = compute_pair_tables(det.start, det.boxes, gt.start, gt.boxes, config.metrics,
                                 config.cs_definition, config.alpha, dontcare,
                                 gap_cap=gap_cap_for(cs_thresholds, config.alpha))
    gate = config.gate()
    levels = ([lv.name for lv in KITTI_DIFFICULTIES] if config.protocol == "kitti"
              else [b.name for b in OVERALL_BANDS])
    thresholds: Dict[str, Dict[str, float]] = {}
    no_dc_start = np.zeros(len(gt) + 1, dtype=np.int64)
    no_dc_det = np.zeros(0, dtype=np.int64)
    cache: Dict[tuple, tuple] = {}  # (metric, threshold) -> candidate arrays (classes share thresholds)
    candidates: Dict[tuple, tuple] = {}
    flags: Dict[tuple, tuple] = {}
    for cls in config.classes:
        thresholds[cls] = {m: config.thresholds.get(m, cls) for m in config.metrics}
        for m in config.metrics:
            key = (m, thresholds[cls][m])
            if key not in cache:
                sim = tables.sim[m]
                gated = m in CS_METRICS and gate is not None
                cand = build_candidates(gt.start, det.start, tables.pair_start, sim,
                                        tables.iou_3d if gated else sim, float(gate) if gated else -np.inf,
                                        thresholds[cls][m])
                if m in tables.dontcare:  # the devkit's DontCare rule (BEV and 3D only)
                    dc = tables.dontcare[m]
                    dc_start, dc_det, _ = build_candidates(gt.start, det.start, tables.pair_start, dc, dc,
                                                           -np.inf, thresholds[cls][m])
                else:
                    dc_start, dc_det = no_dc_start, no_dc_det
                cache[key] = cand + (dc_start, dc_det)
            candidates[(cls, m)] = cache[key]
        for i, level in enumerate(levels):
            if config.protocol == "kitti":
                flags[(cls, level)] = kitti_flags(gt, det, cls, KITTI_DIFFICULTIES[i])
            else:
                flags[(cls, level)] = overall_flags(gt, det, cls, OVERALL_BANDS[i])
    return PreparedEvaluation(config=config, gt_start=gt.start, det_start=det.start, dontcare=dontcare,
                              score=det.score, candidates=candidates, flags=flags, levels=levels,
                              thresholds=thresholds, gate=gate, frame_ids=list(frames.frame_ids))


def curve_of(prep: PreparedEvaluation, cls: str, metric: str, level: str,
             frames: Optional[np.ndarray] = None) -> tuple:
    """``(precision (41,), valid GT count)`` of one class, metric and level of ``prep``, on its
    frames ``frames`` (indices, repeats allowed: a bootstrap draw; default all, in order)."""
    ignored_gt, ignored_det = prep.flags[(cls, level)]
    if frames is None:
        frames = np.arange(len(prep.gt_start) - 1, dtype=np.int64)
        n_gt = int(np.count_nonzero(ignored_gt == 0))
    else:
        frames = np.asarray(frames, dtype=np.int64)
        valid = np.concatenate([[0], np.cumsum(ignored_gt == 0)])
        n_gt = int(np.sum(valid[prep.gt_start[frames + 1]] - valid[prep.gt_start[frames]]))
    prec, _ = precision_curve(prep.gt_start, prep.det_start, ignored_gt, prep.dontcare, ignored_det, prep.score,
                              *prep.candidates[(cls, metric)], frames)
    return prec, n_gt


def evaluate_frameset(frames: FrameSet, config: EvalConfig) -> EvalResult:
    """Evaluate a :class:`FrameSet` (flat arrays) under ``config``."""
    prep = prepare_evaluation(frames, config)
    ap: Dict[str, Dict[str, Dict[str, Dict[str, float]]]] = {}
    curves: Dict[str, Dict[str, Dict[str, np.ndarray]]] = {}
    num_gt: Dict[str, Dict[str, int]] = {}
    for cls in config.classes:
        ap[cls] = {m: {"R40": {}, "R11": {}} for m in config.metrics}
        curves[cls] = {m: {} for m in config.metrics}
        num_gt[cls] = {}
        for level in prep.levels:
            for m in config.metrics:
                prec, num_gt[cls][level] = curve_of(prep, cls, m, level)
                curves[cls][m][level] = prec
                ap[cls][m]["R40"][level] = ap_r40(prec)
                ap[cls][m]["R11"][level] = ap_r11(prec)
    return EvalResult(protocol=config.protocol, cs_definition=config.cs_definition, alpha=config.alpha,
                      levels=prep.levels, ap=ap, precision=curves, num_gt=num_gt, thresholds=prep.thresholds,
                      cs_gate_3d_iou=prep.gate if any(m in CS_METRICS for m in config.metrics) else None,
                      num_frames=frames.gt.num_frames, frame_ids=list(frames.frame_ids))


def evaluate_frames(gt: Sequence[KittiObjects], det: Sequence[KittiObjects],
                    config: Optional[EvalConfig] = None,
                    frame_ids: Optional[Sequence[str]] = None) -> EvalResult:
    """Evaluate in-memory frames: ``gt[f]`` and ``det[f]`` are the objects of frame ``f``.

    Boxes are read as KITTI camera-frame labels (bottom centre, ``h, w, l``, ``ry``);
    ``det[f].score`` must be set (``None`` is taken as all-zero scores only for empty frames).
    """
    config = config or EvalConfig()
    ids = list(frame_ids) if frame_ids is not None else [str(i) for i in range(len(gt))]
    for f, d in enumerate(det):
        if d.score is None and len(d):
            raise ValueError(f"detections of frame {ids[f]} have no scores")
    return evaluate_frameset(FrameSet.from_objects(ids, gt, det), config)


def evaluate_kitti(gt_dir: PathLike, pred_dir: PathLike, config: Optional[EvalConfig] = None,
                   split: Optional[PathLike] = None) -> EvalResult:
    """Evaluate a KITTI-format result directory against a label directory.

    Frames are the ids in ``split`` (one per line) or, without it, every ``*.txt``
    in ``gt_dir``; a frame with no result file has no detections.

    Raises:
        InputError: malformed files (file:line), a listed frame without a GT file.
    """
    return evaluate_frameset(load_frameset(gt_dir, pred_dir, split), config or EvalConfig())
