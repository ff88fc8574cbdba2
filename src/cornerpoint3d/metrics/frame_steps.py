"""Precision curves of many draws of frames at once: each frame's matches as steps of the threshold.

A bootstrap replicate (``metrics.bootstrap``) draws frames with replacement and runs the KITTI
curve (``metrics.matching.precision_curve``) on them. That curve's work depends on the draw in two
places only: the score thresholds come from the TP scores of the frames drawn, and the TP and FP
counts at a threshold are sums over the frames drawn. A frame's own matches do not depend on the
draw: at a threshold they depend only on which of its detections are active (score not below
it). So :func:`frame_steps` matches each frame once per score at which its active set changes
(the devkit's threshold pass once, for its TP scores), and :func:`draw_precision` then computes
the curve of any draw from those steps, weighted by how often the draw holds each frame: a sum
over steps instead of a matching per frame and threshold. The curves are those of
``precision_curve`` on the same draws, value for value (``tests/test_metrics_bootstrap.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cornerpoint3d.geometry.kernel_cache import kernel
from cornerpoint3d.metrics.matching import N_SAMPLE_PTS, _frame_statistics, mark_linked


@dataclass(frozen=True)
class FrameSteps:
    """One class, metric and level of a result set, frame by frame (:func:`frame_steps`).

    Attributes:
        n_gt: ``(F,)`` valid ground truths per frame.
        tp_score, tp_frame: ``(T,)`` the TP scores of the threshold pass over all frames, sorted
            descending, and the frame of each.
        step_score, step_frame, step_tp, step_fp: ``(S,)`` the scores, descending, at which a
            frame's TP or FP count changes as the threshold descends to them, its frame and the
            changes (a frame's counts at threshold ``t`` are the sums of its changes at scores
            ``>= t``).
    """

    n_gt: np.ndarray
    tp_score: np.ndarray
    tp_frame: np.ndarray
    step_score: np.ndarray
    step_frame: np.ndarray
    step_tp: np.ndarray
    step_fp: np.ndarray


@kernel
def _steps(gt_start, det_start, ignored_gt, is_dontcare, ignored_det, score,
           cand_start, cand_det, cand_sim, dc_start, dc_det):
    """The arrays of :class:`FrameSteps`, each frame's in frame order (unsorted)."""
    n_frames = len(gt_start) - 1
    max_det = 1
    for f in range(n_frames):
        max_det = max(max_det, det_start[f + 1] - det_start[f])
    assigned = np.zeros(max_det, dtype=np.bool_)
    linked = np.zeros(max_det, dtype=np.bool_)
    n_gt = np.zeros(n_frames, dtype=np.int64)
    tp_scores = np.empty(max(len(ignored_gt), 1))
    tp_frame = np.empty(max(len(ignored_gt), 1), dtype=np.int64)
    n_tp = 0
    n_det = len(score)
    step_score = np.empty(max(n_det, 1))
    step_frame = np.empty(max(n_det, 1), dtype=np.int64)
    step_tp = np.empty(max(n_det, 1), dtype=np.int64)
    step_fp = np.empty(max(n_det, 1), dtype=np.int64)
    n_steps = 0
    for f in range(n_frames):
        for g in range(gt_start[f], gt_start[f + 1]):
            if ignored_gt[g] == 0:
                n_gt[f] += 1
        tp, fp, fn = _frame_statistics(f, gt_start, det_start, ignored_gt, is_dontcare, ignored_det, score,
                                       cand_start, cand_det, cand_sim, dc_start, dc_det, False, 0.0,
                                       assigned, tp_scores, n_tp)
        for k in range(n_tp, n_tp + tp):
            tp_frame[k] = f
        n_tp += tp
        # As in precision_curve: a detection that is no GT's match candidate and in no DontCare
        # area ("lone") changes no match; once active it is one more FP if valid. The others
        # ("tied") decide the matches, so the frame is matched again where one becomes active.
        d0 = det_start[f]
        d1 = det_start[f + 1]
        mark_linked(f, gt_start, det_start, is_dontcare, cand_start, cand_det, dc_start, dc_det, linked)
        order = np.argsort(-score[d0:d1], kind="mergesort") + d0
        tp_now = 0
        fp_now = 0
        active_lone = 0
        tied_fp = 0
        i = 0
        while i < len(order):
            level = score[order[i]]
            rematch = False
            while i < len(order) and score[order[i]] == level:
                d = order[i]
                if ignored_det[d] != -1:
                    if linked[d - d0]:
                        rematch = True
                    elif ignored_det[d] == 0:
                        active_lone += 1
                i += 1
            tp = tp_now
            if rematch:
                tp, fp, fn = _frame_statistics(f, gt_start, det_start, ignored_gt, is_dontcare, ignored_det,
                                               score, cand_start, cand_det, cand_sim, dc_start, dc_det, True,
                                               level, assigned, tp_scores, 0)
                tied_fp = fp - active_lone  # its FPs counted the active lone valid ones too
            fp = tied_fp + active_lone
            if tp != tp_now or fp != fp_now:
                step_score[n_steps] = level
                step_frame[n_steps] = f
                step_tp[n_steps] = tp - tp_now
                step_fp[n_steps] = fp - fp_now
                n_steps += 1
                tp_now = tp
                fp_now = fp
    return (n_gt, tp_scores[:n_tp], tp_frame[:n_tp], step_score[:n_steps], step_frame[:n_steps],
            step_tp[:n_steps], step_fp[:n_steps])


def frame_steps(gt_start: np.ndarray, det_start: np.ndarray, ignored_gt: np.ndarray, is_dontcare: np.ndarray,
                ignored_det: np.ndarray, score: np.ndarray, cand_start: np.ndarray, cand_det: np.ndarray,
                cand_sim: np.ndarray, dc_start: np.ndarray, dc_det: np.ndarray) -> FrameSteps:
    """The :class:`FrameSteps` of one class, metric and level: the arguments of
    ``metrics.matching.precision_curve`` but the frames (every frame of the set counts)."""
    n_gt, tp_score, tp_frame, step_score, step_frame, step_tp, step_fp = _steps(
        gt_start, det_start, ignored_gt, is_dontcare, ignored_det, score, cand_start, cand_det, cand_sim,
        dc_start, dc_det)
    by_tp = np.argsort(-tp_score, kind="stable")
    by_step = np.argsort(-step_score, kind="stable")
    return FrameSteps(n_gt=n_gt, tp_score=tp_score[by_tp], tp_frame=tp_frame[by_tp],
                      step_score=step_score[by_step], step_frame=step_frame[by_step],
                      step_tp=step_tp[by_step], step_fp=step_fp[by_step])


@kernel
def _draw_precision(weights, n_gt_frame, tp_score, tp_frame, step_score, step_frame, step_tp, step_fp):
    """``(R, 41)`` precision of each row of ``weights`` (copies of each frame in a draw)."""
    n_draws = weights.shape[0]
    out = np.zeros((n_draws, N_SAMPLE_PTS))
    thresholds = np.empty(N_SAMPLE_PTS)
    tps = np.zeros(N_SAMPLE_PTS, dtype=np.int64)
    fps = np.zeros(N_SAMPLE_PTS, dtype=np.int64)
    for r in range(n_draws):
        w = weights[r]
        n_gt = 0
        for f in range(len(n_gt_frame)):
            n_gt += w[f] * n_gt_frame[f]
        if n_gt == 0:
            continue
        n = 0
        for k in range(len(tp_frame)):
            n += w[tp_frame[k]]
        # metrics.matching.score_thresholds over the draw's TP scores, each frame's as often as drawn
        nt = 0
        current_recall = 0.0
        i = 0
        for k in range(len(tp_score)):
            for _ in range(w[tp_frame[k]]):
                l_recall = (i + 1) / n_gt
                if i < n - 1:
                    r_recall = (i + 2) / n_gt
                else:
                    r_recall = l_recall
                if not ((r_recall - current_recall) < (current_recall - l_recall) and i < n - 1):
                    if nt < N_SAMPLE_PTS:
                        thresholds[nt] = tp_score[k]
                        nt += 1
                        current_recall += 1.0 / (N_SAMPLE_PTS - 1.0)
                i += 1
        tp_sum = 0
        fp_sum = 0
        s = 0
        for t in range(nt):
            while s < len(step_score) and step_score[s] >= thresholds[t]:
                tp_sum += w[step_frame[s]] * step_tp[s]
                fp_sum += w[step_frame[s]] * step_fp[s]
                s += 1
            tps[t] = tp_sum
            fps[t] = fp_sum
        for t in range(nt):
            denom = tps[t] + fps[t]
            out[r, t] = tps[t] / denom if denom > 0 else 0.0
        for t in range(nt - 2, -1, -1):
            out[r, t] = max(out[r, t], out[r, t + 1])
    return out


def draw_precision(steps: FrameSteps, draws: np.ndarray) -> np.ndarray:
    """``(R, 41)`` interpolated precision of each draw: ``draws`` ``(R, F')`` frame indices (repeats
    allowed), each row what ``metrics.matching.precision_curve`` takes as ``frames``."""
    draws = np.asarray(draws, dtype=np.int64)
    n_frames = len(steps.n_gt)
    rows = draws.shape[0]
    weights = np.bincount((draws + n_frames * np.arange(rows)[:, None]).ravel(),
                          minlength=rows * n_frames).reshape(rows, n_frames)
    return _draw_precision(weights, steps.n_gt, steps.tp_score, steps.tp_frame, steps.step_score,
                           steps.step_frame, steps.step_tp, steps.step_fp)
