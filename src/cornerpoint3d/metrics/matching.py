"""Greedy KITTI matching and the precision curve (numba kernels over flat arrays).

This follows the rules of the official KITTI object devkit
(``evaluate_object.cpp``: ``computeStatistics``, ``getThresholds``, ``eval_class``),
re-written from its description, with one extension: an optional second gate
(``gate > gate_min``) on every match, which the released EdgeHead code uses for
its CS metrics (3D IoU > 0.5).

The similarity tables are first reduced to match candidates per GT
(:func:`build_candidates`: similarity above the threshold and gate), which makes
the repeated matching cost proportional to the candidates, not to all pairs.

Flags (per class and difficulty, computed by the protocol modules):

- ``ignored_gt``: 0 valid (counts in n_gt), 1 ignored (neighbour class or outside
  the difficulty; a detection matched to it is consumed), -1 not considered.
- ``ignored_det``: 0 valid, 1 too small (never an FP; may be consumed),
  -1 not considered (another class).

Matching, GT by GT in label order, candidates = not -1, not yet assigned, score
not below the threshold, similarity strictly above ``min_overlap`` (and gate):

- threshold pass (``compute_fp`` False): the candidate with the highest score;
- precision pass: the valid candidate with the highest similarity; a too-small
  candidate only while nothing else was found.

Outcomes: no match on a valid GT -> FN; match on an ignored GT or with a
too-small detection -> the detection is consumed (neither TP nor FN); otherwise
TP. FP = unassigned valid detections above the threshold, minus those whose
DontCare overlap exceeds ``min_overlap`` (each such detection is assigned to the
first DontCare area that covers it). Precision at a threshold with neither TP nor
FP is 0 here (the devkit would compute 0/0); that needs every detection above the
threshold to be consumed by ignored GTs, too small, or inside DontCare areas.
"""

from __future__ import annotations

import numpy as np

from cornerpoint3d.geometry.kernel_cache import kernel

N_SAMPLE_PTS = 41
_NO_DETECTION = -10000000.0


@kernel
def build_candidates(gt_start, det_start, pair_start, sim, gate, gate_min, min_overlap):
    """Per GT row, the detections of its frame that can match it: ``sim > min_overlap`` and ``gate > gate_min``.

    Returns CSR arrays ``(cand_start (G+1,), cand_det (C,), cand_sim (C,))``; within a GT the
    detections keep their file order, which the devkit's tie-breaks depend on.
    """
    n_gt_rows = gt_start[-1]
    cand_start = np.zeros(n_gt_rows + 1, dtype=np.int64)
    for f in range(len(gt_start) - 1):
        g0 = gt_start[f]
        ng = gt_start[f + 1] - g0
        d0 = det_start[f]
        base = pair_start[f]
        for d in range(d0, det_start[f + 1]):
            for j in range(ng):
                k = base + (d - d0) * ng + j
                if sim[k] > min_overlap and gate[k] > gate_min:
                    cand_start[g0 + j + 1] += 1
    for g in range(n_gt_rows):
        cand_start[g + 1] += cand_start[g]
    cand_det = np.empty(cand_start[-1], dtype=np.int64)
    cand_sim = np.empty(cand_start[-1])
    fill = cand_start[:-1].copy()
    for f in range(len(gt_start) - 1):
        g0 = gt_start[f]
        ng = gt_start[f + 1] - g0
        d0 = det_start[f]
        base = pair_start[f]
        for d in range(d0, det_start[f + 1]):  # ascending d: file order within each GT
            for j in range(ng):
                k = base + (d - d0) * ng + j
                if sim[k] > min_overlap and gate[k] > gate_min:
                    c = fill[g0 + j]
                    cand_det[c] = d
                    cand_sim[c] = sim[k]
                    fill[g0 + j] = c + 1
    return cand_start, cand_det, cand_sim


@kernel
def _frame_statistics(f, gt_start, det_start, ignored_gt, is_dontcare, ignored_det, score,
                      cand_start, cand_det, cand_sim, dc_start, dc_det, compute_fp, thresh,
                      assigned, tp_scores, n_tp_scores):
    """TP/FP/FN of one frame; in the threshold pass TP scores are appended to ``tp_scores``."""
    g0 = gt_start[f]
    g1 = gt_start[f + 1]
    d0 = det_start[f]
    d1 = det_start[f + 1]
    for d in range(d0, d1):
        assigned[d - d0] = False
    tp = 0
    fp = 0
    fn = 0
    for g in range(g0, g1):
        if ignored_gt[g] == -1:
            continue
        det_idx = -1
        valid_detection = _NO_DETECTION
        max_overlap = 0.0
        assigned_ignored_det = False
        for c in range(cand_start[g], cand_start[g + 1]):
            d = cand_det[c]
            if ignored_det[d] == -1 or assigned[d - d0]:
                continue
            if compute_fp and score[d] < thresh:
                continue
            overlap = cand_sim[c]  # > min_overlap (and the gate) by construction
            if not compute_fp:
                if score[d] > valid_detection:
                    det_idx = d
                    valid_detection = score[d]
            elif (overlap > max_overlap or assigned_ignored_det) and ignored_det[d] == 0:
                max_overlap = overlap
                det_idx = d
                valid_detection = 1.0
                assigned_ignored_det = False
            elif valid_detection == _NO_DETECTION and ignored_det[d] == 1:
                det_idx = d
                valid_detection = 1.0
                assigned_ignored_det = True
        if valid_detection == _NO_DETECTION:
            if ignored_gt[g] == 0:
                fn += 1
        elif ignored_gt[g] == 1 or ignored_det[det_idx] == 1:
            assigned[det_idx - d0] = True
        else:
            tp += 1
            if not compute_fp:
                tp_scores[n_tp_scores + tp - 1] = score[det_idx]
            assigned[det_idx - d0] = True
    if compute_fp:
        for d in range(d0, d1):
            if not (assigned[d - d0] or ignored_det[d] != 0 or score[d] < thresh):
                fp += 1
        nstuff = 0
        for g in range(g0, g1):
            if not is_dontcare[g]:
                continue
            for c in range(dc_start[g], dc_start[g + 1]):
                d = dc_det[c]
                if assigned[d - d0] or ignored_det[d] != 0 or score[d] < thresh:
                    continue
                assigned[d - d0] = True
                nstuff += 1
        fp -= nstuff
    return tp, fp, fn


@kernel
def mark_linked(f, gt_start, det_start, is_dontcare, cand_start, cand_det, dc_start, dc_det, linked):
    """``linked[d - det_start[f]]``: whether detection ``d`` of frame ``f`` is a match candidate of
    one of its GTs or lies in one of its DontCare areas (the "tied" detections of
    :func:`precision_curve`; the others are "lone")."""
    d0 = det_start[f]
    for d in range(d0, det_start[f + 1]):
        linked[d - d0] = False
    for g in range(gt_start[f], gt_start[f + 1]):
        for c in range(cand_start[g], cand_start[g + 1]):
            linked[cand_det[c] - d0] = True
        if is_dontcare[g]:
            for c in range(dc_start[g], dc_start[g + 1]):
                linked[dc_det[c] - d0] = True


@kernel
def score_thresholds(scores: np.ndarray, n_gt: int) -> np.ndarray:
    """The devkit's recall-discretising score thresholds (at most 41) from TP scores."""
    v = np.sort(scores)[::-1]
    out = np.empty(N_SAMPLE_PTS)
    n_out = 0
    current_recall = 0.0
    n = len(v)
    for i in range(n):
        l_recall = (i + 1) / n_gt
        if i < n - 1:
            r_recall = (i + 2) / n_gt
        else:
            r_recall = l_recall
        if (r_recall - current_recall) < (current_recall - l_recall) and i < n - 1:
            continue
        if n_out == N_SAMPLE_PTS:  # cannot happen with exact arithmetic; guard the buffer
            break
        out[n_out] = v[i]
        n_out += 1
        current_recall += 1.0 / (N_SAMPLE_PTS - 1.0)
    return out[:n_out]


@kernel
def precision_curve(gt_start, det_start, ignored_gt, is_dontcare, ignored_det, score,
                    cand_start, cand_det, cand_sim, dc_start, dc_det, frames):
    """The 41-point interpolated precision of one class/difficulty/metric (devkit ``eval_class``)
    on the frames ``frames`` (indices; repeats allowed: a bootstrap replicate is its draw of
    frames, the arrays stay those of the whole set).

    ``cand_*``: match candidates per GT (:func:`build_candidates` on the similarity);
    ``dc_*``: per DontCare row, the detections whose DontCare overlap exceeds the threshold
    (empty ranges disable the suppression). Returns ``(precision (41,), n_thresholds)``;
    unused slots are 0.
    """
    max_det = 0
    n_rows = 0
    n_gt = 0
    for f in frames:
        max_det = max(max_det, det_start[f + 1] - det_start[f])
        n_rows += gt_start[f + 1] - gt_start[f]
        for g in range(gt_start[f], gt_start[f + 1]):
            if ignored_gt[g] == 0:
                n_gt += 1
    assigned = np.zeros(max(max_det, 1), dtype=np.bool_)
    tp_scores = np.empty(max(n_rows, 1))
    n_scores = 0
    for f in frames:
        tp, fp, fn = _frame_statistics(f, gt_start, det_start, ignored_gt, is_dontcare, ignored_det, score,
                                       cand_start, cand_det, cand_sim, dc_start, dc_det, False, 0.0,
                                       assigned, tp_scores, n_scores)
        n_scores += tp
    precision = np.zeros(N_SAMPLE_PTS)
    if n_gt == 0:
        return precision, 0
    thresholds = score_thresholds(tp_scores[:n_scores], n_gt)
    nt = len(thresholds)
    tps = np.zeros(nt, dtype=np.int64)
    fps = np.zeros(nt, dtype=np.int64)
    # the first threshold (they descend) at which each detection is active (score >= it; nt: never)
    first = np.empty(len(score), dtype=np.int64)
    for d in range(len(score)):
        lo, hi = 0, nt
        while lo < hi:
            mid = (lo + hi) // 2
            if score[d] >= thresholds[mid]:
                hi = mid
            else:
                lo = mid + 1
        first[d] = lo
    linked = np.zeros(max(max_det, 1), dtype=np.bool_)
    new_tied = np.zeros(nt + 1, dtype=np.int64)
    new_lone = np.zeros(nt + 1, dtype=np.int64)
    for f in frames:
        # A considered detection that is no GT's match candidate and in no DontCare area ("lone")
        # is never matched nor suppressed: once active it is one more FP if valid, nothing if too
        # small, and changes no match. The others ("tied") decide the frame's matches. The active
        # tied set only grows as the thresholds descend; while it stays the same, so do the
        # frame's matches and the TP and FP among the tied: only a threshold at which a tied
        # detection becomes active needs the frame matched again.
        d0 = det_start[f]
        mark_linked(f, gt_start, det_start, is_dontcare, cand_start, cand_det, dc_start, dc_det, linked)
        new_tied[:] = 0
        new_lone[:] = 0
        for d in range(d0, det_start[f + 1]):
            if ignored_det[d] == -1:
                continue
            if linked[d - d0]:
                new_tied[first[d]] += 1
            elif ignored_det[d] == 0:
                new_lone[first[d]] += 1
        active_tied = 0
        active_lone = 0
        tp = 0
        tied_fp = 0
        for t in range(nt):
            active_lone += new_lone[t]
            if new_tied[t] > 0:
                active_tied += new_tied[t]
                tp, fp, fn = _frame_statistics(f, gt_start, det_start, ignored_gt, is_dontcare,
                                               ignored_det, score, cand_start, cand_det, cand_sim,
                                               dc_start, dc_det, True, thresholds[t], assigned,
                                               tp_scores, 0)
                tied_fp = fp - active_lone  # its FPs counted the active lone valid ones too
            tps[t] += tp
            fps[t] += tied_fp + active_lone
    for t in range(nt):
        denom = tps[t] + fps[t]
        precision[t] = tps[t] / denom if denom > 0 else 0.0
    for t in range(nt - 2, -1, -1):
        precision[t] = max(precision[t], precision[t + 1])
    return precision, nt


def ap_r40(precision: np.ndarray) -> float:
    """AP (percent) over recall points 1/40 .. 40/40 (recall 0 excluded)."""
    return float(np.sum(precision[1:N_SAMPLE_PTS]) / 40.0 * 100.0)


def ap_r11(precision: np.ndarray) -> float:
    """AP (percent) over the 11 points 0, 4, ..., 40 of the 41-point curve."""
    return float(np.sum(precision[0:N_SAMPLE_PTS:4]) / 11.0 * 100.0)
