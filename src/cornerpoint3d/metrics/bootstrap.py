"""Bootstrap intervals of AP over target frames, and of the AP difference of two result sets.

The frames of a target set are the sampling unit: a replicate draws F frames with replacement
and recomputes every AP on them (the whole KITTI / overall matching, thresholds and curves, not
a resampling of matches). The similarity tables, match candidates and protocol flags are computed
once (``metrics.evaluate.prepare_evaluation``), and so is each frame's matching at every score
where it changes (``metrics.frame_steps``): a replicate is only its draw of frame indices, whose
curves are sums over those steps, the curves the matching kernel gives on the drawn frames
(``metrics.evaluate.curve_of``) value for value. A thousand replicates of a 200-frame set take
well under a second a curve.

:func:`bootstrap_difference` draws the *same* frames for two result sets on the same ground
truth (a paired bootstrap): the interval of ``AP_B - AP_A``; when it contains 0 the difference
lies within the noise of the target set.

Intervals are percentile intervals (``confidence`` 0.95: the 2.5th and 97.5th percentiles).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Dict, Optional, Sequence

import numpy as np

from cornerpoint3d.metrics.config import EvalConfig
from cornerpoint3d.metrics.evaluate import PreparedEvaluation, curve_of, prepare_evaluation
from cornerpoint3d.metrics.frame_steps import draw_precision, frame_steps
from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.matching import ap_r11, ap_r40

#: ``[cls][metric][R40 | R11][level]`` -> value, the shape of ``EvalResult.ap``
Table = Dict[str, Dict[str, Dict[str, Dict[str, "Interval"]]]]


@dataclass(frozen=True)
class Interval:
    """An AP (or AP difference, percent) with its bootstrap interval.

    Attributes:
        value: on the whole target set.
        low, high: the percentile interval; std: of the replicates.
    """

    value: float
    low: float
    high: float
    std: float

    @property
    def contains_zero(self) -> bool:
        """Whether 0 lies in the interval (for a difference: within the noise)."""
        return self.low <= 0.0 <= self.high

    def to_json(self) -> dict:
        return {"value": self.value, "low": self.low, "high": self.high, "std": self.std}


def _all_ap(prep: PreparedEvaluation, frames: Optional[np.ndarray] = None) -> Dict[tuple, float]:
    """``{(cls, metric, sampling, level): AP}`` of ``prep`` on its frames ``frames`` (default all)."""
    out = {}
    cfg = prep.config
    for cls in cfg.classes:
        for m in cfg.metrics:
            for level in prep.levels:
                prec, _ = curve_of(prep, cls, m, level, frames)
                out[(cls, m, "R40", level)] = ap_r40(prec)
                out[(cls, m, "R11", level)] = ap_r11(prec)
    return out


def _replicate_aps(prep: PreparedEvaluation, draws: np.ndarray) -> Dict[tuple, np.ndarray]:
    """``{(cls, metric, sampling, level): (R,) AP}`` of ``prep`` on each row of ``draws`` ``(R, F)``:
    row ``i`` is ``_all_ap(prep, draws[i])``, computed from each frame's steps at once."""
    out = {}
    cfg = prep.config
    for cls in cfg.classes:
        for m in cfg.metrics:
            cand = prep.candidates[(cls, m)]
            for level in prep.levels:
                ignored_gt, ignored_det = prep.flags[(cls, level)]
                steps = frame_steps(prep.gt_start, prep.det_start, ignored_gt, prep.dontcare, ignored_det,
                                    prep.score, *cand)
                prec = draw_precision(steps, draws)
                out[(cls, m, "R40", level)] = np.array([ap_r40(p) for p in prec])
                out[(cls, m, "R11", level)] = np.array([ap_r11(p) for p in prec])
    return out


def _only_levels(prep: PreparedEvaluation, levels: Optional[Sequence[str]]) -> PreparedEvaluation:
    """``prep`` computing only ``levels`` (all of them when ``None``): a report that shows one
    difficulty need not match the others in every replicate."""
    if levels is None:
        return prep
    unknown = [lv for lv in levels if lv not in prep.levels]
    if unknown:
        raise ValueError(f"unknown levels {unknown} for protocol {prep.config.protocol} (levels: {prep.levels})")
    kept = [lv for lv in prep.levels if lv in levels]
    return dataclasses.replace(prep, levels=kept, flags={k: v for k, v in prep.flags.items() if k[1] in kept})


def _table(point: Dict[tuple, float], reps: Dict[tuple, np.ndarray], confidence: float) -> Table:
    lo, hi = 50.0 * (1.0 - confidence), 50.0 * (1.0 + confidence)
    table: Table = {}
    for (cls, m, s, level), value in point.items():
        r = reps[(cls, m, s, level)]
        table.setdefault(cls, {}).setdefault(m, {}).setdefault(s, {})[level] = Interval(
            value=float(value), low=float(np.percentile(r, lo)), high=float(np.percentile(r, hi)),
            std=float(np.std(r)))
    return table


def _draws(num_frames: int, replicates: int, seed: int) -> np.ndarray:
    if num_frames < 1:
        raise ValueError("the bootstrap needs at least one frame")
    if replicates < 2:
        raise ValueError(f"replicates must be >= 2, got {replicates}")
    return np.random.default_rng(seed).integers(0, num_frames, size=(replicates, num_frames))


def bootstrap_ap(frames: FrameSet, config: EvalConfig, replicates: int = 1000, seed: int = 0,
                 confidence: float = 0.95, levels: Optional[Sequence[str]] = None) -> Table:
    """Every AP of ``frames`` under ``config`` with its bootstrap interval over frames (module doc).

    ``levels``: only these difficulties or bands (default: all of the protocol's); the draws,
    hence the intervals of the levels computed, do not depend on it."""
    prep = _only_levels(prepare_evaluation(frames, config), levels)
    point = _all_ap(prep)
    reps = _replicate_aps(prep, _draws(len(frames.frame_ids), replicates, seed))
    return _table(point, reps, confidence)


def bootstrap_difference(frames_a: FrameSet, frames_b: FrameSet, config: EvalConfig, replicates: int = 1000,
                         seed: int = 0, confidence: float = 0.95, levels: Optional[Sequence[str]] = None) -> Table:
    """``AP_B - AP_A`` with its paired bootstrap interval: both result sets on the same frames
    (same ids, in the same order) in every replicate (module doc); ``levels`` as in
    :func:`bootstrap_ap`."""
    if list(frames_a.frame_ids) != list(frames_b.frame_ids):
        raise ValueError("the two result sets must cover the same frames, in the same order")
    prep_a = _only_levels(prepare_evaluation(frames_a, config), levels)
    prep_b = _only_levels(prepare_evaluation(frames_b, config), levels)
    a, b = _all_ap(prep_a), _all_ap(prep_b)
    point = {k: b[k] - a[k] for k in a}
    draws = _draws(len(frames_a.frame_ids), replicates, seed)
    ra, rb = _replicate_aps(prep_a, draws), _replicate_aps(prep_b, draws)
    reps = {k: rb[k] - ra[k] for k in point}
    return _table(point, reps, confidence)


def bootstrap_mean_difference(sets_b: Sequence[FrameSet], sets_a: Sequence[FrameSet], config: EvalConfig,
                              replicates: int = 1000, seed: int = 0, confidence: float = 0.95,
                              levels: Optional[Sequence[str]] = None) -> Table:
    """``mean AP over sets_b - mean AP over sets_a`` (``sets_a`` empty: the mean of ``sets_b``),
    the same frames drawn for every set in each replicate: the interval of the AP of several
    trainings of one recipe averaged (their test outputs on one target), or of the difference
    of two such means. Every set covers the same frames in the same order; ``levels`` as in
    :func:`bootstrap_ap`. One set each gives :func:`bootstrap_ap` / :func:`bootstrap_difference`."""
    if not sets_b:
        raise ValueError("bootstrap_mean_difference needs at least one result set")
    ids = list(sets_b[0].frame_ids)
    if any(list(s.frame_ids) != ids for s in list(sets_b) + list(sets_a)):
        raise ValueError("the result sets must cover the same frames, in the same order")
    preps_b = [_only_levels(prepare_evaluation(s, config), levels) for s in sets_b]
    preps_a = [_only_levels(prepare_evaluation(s, config), levels) for s in sets_a]

    def mean_difference(aps_b, aps_a):
        return {k: float(np.mean([ap[k] for ap in aps_b])) - (float(np.mean([ap[k] for ap in aps_a])) if aps_a else 0.0)
                for k in aps_b[0]}

    point = mean_difference([_all_ap(p) for p in preps_b], [_all_ap(p) for p in preps_a])
    reps = {k: np.empty(replicates) for k in point}
    draws = _draws(len(ids), replicates, seed)
    reps_b = [_replicate_aps(p, draws) for p in preps_b]
    reps_a = [_replicate_aps(p, draws) for p in preps_a]
    for i in range(replicates):
        got = mean_difference([{k: float(r[k][i]) for k in r} for r in reps_b],
                              [{k: float(r[k][i]) for k in r} for r in reps_a])
        for k, v in got.items():
            reps[k][i] = v
    return _table(point, reps, confidence)


def interval_table_json(table: Table) -> dict:
    """``table`` as plain data (``{"value", "low", "high", "std"}`` leaves)."""
    return {c: {m: {s: {lv: iv.to_json() for lv, iv in by_l.items()} for s, by_l in by_s.items()}
                for m, by_s in by_m.items()} for c, by_m in table.items()}


__all__ = ["Interval", "bootstrap_ap", "bootstrap_difference", "bootstrap_mean_difference", "interval_table_json"]
