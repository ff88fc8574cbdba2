"""The KITTI protocol: class/difficulty rules, matching, thresholds, AP; against a plain transcription."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cornerpoint3d.data.formats.kitti import KittiObjects
from cornerpoint3d.metrics.config import EvalConfig, MatchThresholds
from cornerpoint3d.metrics.evaluate import evaluate_frames
from cornerpoint3d.metrics.matching import ap_r11, ap_r40, score_thresholds
from cornerpoint3d.metrics.synthetic import ground_truth_as_detections, random_set


REPEAT = 41


def obj(name, x, z, l=4.0, w=1.6, h=1.5, ry=0.0, y=1.6, bbox=(100, 100, 200, 160), trunc=0.0, occ=0,
        score=None):
    return dict(name=name, x=x, z=z, l=l, w=w, h=h, ry=ry, y=y, bbox=bbox, trunc=trunc, occ=occ, score=score)


def frame(rows, det=False):
    n = len(rows)
    if n == 0:
        return KittiObjects.empty(with_score=det)
    return KittiObjects(
        name=np.array([r["name"] for r in rows], dtype=object),
        truncated=np.array([r["trunc"] for r in rows], float),
        occluded=np.array([r["occ"] for r in rows], np.int64),
        alpha=np.zeros(n), bbox=np.array([r["bbox"] for r in rows], float),
        dimensions=np.array([[r["h"], r["w"], r["l"]] for r in rows], float),
        location=np.array([[r["x"], r["y"], r["z"]] for r in rows], float),
        rotation_y=np.array([r["ry"] for r in rows], float),
        score=np.array([r["score"] for r in rows], float) if det else None)


def ev(gts, dets, repeat=REPEAT, **kw):
    """Evaluate the frames, each repeated ``repeat`` times.

    KITTI AP depends on the GT count: with n_gt valid objects the first score threshold sits at
    recall 1/n_gt in slot 0, so a perfect detector reaches AP 100 only with n_gt >= 41. The scenarios
    below are therefore repeated 41 times, which leaves the precision of every slot unchanged.
    """
    kw.setdefault("classes", ("Car",))
    kw.setdefault("metrics", ("bev", "3d"))
    return evaluate_frames([frame(g) for g in gts] * repeat, [frame(d, det=True) for d in dets] * repeat,
                           EvalConfig(**kw))


def test_gt_fed_back_gives_100_everywhere():
    gts, _ = random_set(500, seed=3)
    dets = ground_truth_as_detections(gts)
    for definition in ("paper", "released"):
        res = evaluate_frames(gts, dets, EvalConfig(cs_definition=definition))
        for cls in ("Car", "Pedestrian", "Cyclist"):
            for m in ("bev", "3d", "cs_bev", "cs_abs"):
                for s in ("R40", "R11"):
                    for lv in ("easy", "moderate", "hard"):
                        assert res.num_gt[cls][lv] >= 41
                        assert res.ap[cls][m][s][lv] == pytest.approx(100.0), (cls, m, s, lv)


def test_single_tp_and_fp():
    gt = [obj("Car", 0, 20)]
    assert ev([gt], [[obj("Car", 0, 20, score=0.9)]]).ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(100)
    # an FP with a higher score than the TP: precision at recall 1 is 1/2
    r = ev([gt], [[obj("Car", 0, 20, score=0.5), obj("Car", 10, 40, score=0.9)]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(50.0)
    assert r.ap["Car"]["bev"]["R11"]["moderate"] == pytest.approx(50.0)
    # an FP with a lower score does not hurt
    r = ev([gt], [[obj("Car", 0, 20, score=0.9), obj("Car", 10, 40, score=0.5)]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(100.0)


def test_van_is_ignored_and_other_classes_are_false_positives():
    gt = [obj("Car", 0, 20), obj("Van", 5, 30), obj("Truck", -5, 30, l=8, w=2.5)]
    dets = [obj("Car", 0, 20, score=0.5), obj("Car", 5, 30, score=0.9), obj("Car", -5, 30, l=8, w=2.5, score=0.8)]
    r = ev([gt], [dets])
    # the Van match is consumed (no FP); the Truck match is an FP ranked above the TP: precision 1/2
    assert r.num_gt["Car"]["moderate"] == REPEAT
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(50.0)
    # a Van *detection* is not considered when evaluating Car
    r = ev([gt[:1]], [[obj("Car", 0, 20, score=0.5), obj("Van", 10, 30, score=0.9)]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(100.0)
    # case-insensitive names, as the devkit's strcasecmp
    r = ev([[obj("car", 0, 20)]], [[obj("CAR", 0, 20, score=0.5)]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(100.0)


def test_dontcare_suppresses_only_overlapping_detections():
    dc = obj("DontCare", 3, 30, l=6, w=6, h=3)
    gt = [obj("Car", 0, 20), dc]
    fp_in_dc = obj("Car", 3, 30, score=0.9)
    r = ev([gt], [[obj("Car", 0, 20, score=0.5), fp_in_dc]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(100.0)
    # the usual placeholder DontCare (-1 sizes at -1000) suppresses nothing in BEV/3D
    placeholder = obj("DontCare", -1000, -1000, l=-1, w=-1, h=-1, y=-1000)
    r = ev([[gt[0], placeholder]], [[obj("Car", 0, 20, score=0.5), fp_in_dc]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(50.0)


def test_too_small_detection_is_never_fp_and_consumes_its_gt():
    small = (100, 100, 200, 124.9)  # int(24.9) = 24 < 25
    gt = [obj("Car", 0, 20), obj("Car", 8, 40)]
    r = ev([gt], [[obj("Car", 0, 20, score=0.5), obj("Car", 8, 40, score=0.9, bbox=small)]])
    # the small detection matches GT 2, which is then neither TP nor FN; GT 1 is a TP: precision 1
    # wherever there is a threshold. n_gt counts both GTs but only REPEAT TPs exist: 21 of 41 slots
    assert r.num_gt["Car"]["moderate"] == 2 * REPEAT
    prec = r.precision["Car"]["bev"]["moderate"]
    assert np.all(prec[:21] == 1.0) and np.all(prec[21:] == 0.0)
    # height 25.0 exactly is not too small (int(25.0) = 25)
    ok = (100, 100, 200, 125.0)
    r = ev([gt], [[obj("Car", 0, 20, score=0.5), obj("Car", 8, 40, score=0.9, bbox=ok)]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(100.0)
    # a too-small detection far from any GT is not an FP either
    r = ev([gt[:1]], [[obj("Car", 0, 20, score=0.5), obj("Car", 20, 60, score=0.9, bbox=small)]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == pytest.approx(100.0)


def test_difficulty_limits():
    gts = [[obj("Car", 0, 20, bbox=(0, 0, 10, 40.0))],  # height 40: not easy (<= 40), moderate
           [obj("Car", 0, 20, occ=1)],                   # occluded 1: moderate
           [obj("Car", 0, 20, trunc=0.4)],               # truncation 0.4: hard only
           [obj("Car", 0, 20, bbox=(0, 0, 10, 25.0))]]   # height 25: ignored everywhere
    dets = [[obj("Car", 0, 20, score=0.9, bbox=(0, 0, 10, 50))] for _ in gts]
    r = ev(gts, dets)
    assert r.num_gt["Car"] == {"easy": 0, "moderate": 2 * REPEAT, "hard": 3 * REPEAT}
    assert r.ap["Car"]["bev"]["R40"]["easy"] == 0.0


def test_empty_sets_and_frames_without_detections():
    r = ev([[], []], [[], []])
    assert r.ap["Car"]["bev"]["R40"] == {"easy": 0.0, "moderate": 0.0, "hard": 0.0}
    r = ev([[obj("Car", 0, 20)], [obj("Car", 0, 20)]], [[obj("Car", 0, 20, score=0.9)], []])
    prec = r.precision["Car"]["bev"]["moderate"]
    assert np.all(prec[:21] == 1.0) and np.all(prec[21:] == 0.0)  # recall stops at 1/2
    # a single GT: one threshold, in slot 0 (the devkit's discretisation): R40 0, R11 100/11
    r = ev([[obj("Car", 0, 20)]], [[obj("Car", 0, 20, score=0.9)]], repeat=1)
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == 0.0
    assert r.ap["Car"]["bev"]["R11"]["moderate"] == pytest.approx(100 / 11)
    r = ev([[]], [[obj("Car", 0, 20, score=0.9)]])
    assert r.ap["Car"]["bev"]["R40"]["moderate"] == 0.0


def test_thresholds_and_released_gate():
    # ry = 0: l runs along x_cam, w along z_cam. GT spans x [1.05, 4.95], z [19.2, 20.8]; nearest corner (1.05, 19.2)
    gt = [obj("Car", 3.0, 20, l=3.9, w=1.6, h=1.56)]
    # shares the nearest corner, its two edges and the bottom, but is much larger: CS-ABS 1, 3D IoU 0.448
    big = obj("Car", 3.65, 20.3, l=5.2, w=2.2, h=1.9, score=0.9)
    kw = dict(metrics=("3d", "cs_abs"))
    paper = ev([gt], [[big]], cs_definition="paper", **kw)
    released = ev([gt], [[big]], cs_definition="released", **kw)
    assert paper.ap["Car"]["cs_abs"]["R40"]["moderate"] == pytest.approx(100.0)
    assert released.ap["Car"]["cs_abs"]["R40"]["moderate"] == 0.0  # gated by 3D IoU <= 0.5
    assert released.cs_gate_3d_iou == 0.5 and paper.cs_gate_3d_iou is None
    ungated = ev([gt], [[big]], cs_definition="released", cs_gate_3d_iou=None, **kw)
    assert ungated.ap["Car"]["cs_abs"]["R40"]["moderate"] == pytest.approx(100.0)
    t = MatchThresholds()
    t.set("3d", 0.4, "Car")
    loose = ev([gt], [[big]], thresholds=t, **kw)
    assert loose.ap["Car"]["3d"]["R40"]["moderate"] == pytest.approx(100.0)
    assert loose.thresholds["Car"] == {"3d": 0.4, "cs_abs": 0.7}


def test_score_thresholds_rule():
    # 4 GT, 4 TP scores: keeps thresholds so that recall steps approach k/40
    t = score_thresholds(np.array([0.9, 0.8, 0.7, 0.6]), 4)
    np.testing.assert_allclose(t, [0.9, 0.8, 0.7, 0.6])
    t = score_thresholds(np.linspace(1, 0.01, 100), 100)
    assert len(t) == 41 and t[0] == 1.0
    assert len(score_thresholds(np.zeros(0), 5)) == 0


def test_ap_sampling():
    prec = np.ones(41)
    assert ap_r40(prec) == pytest.approx(100.0) and ap_r11(prec) == pytest.approx(100.0)
    prec = np.zeros(41)
    prec[0] = 1.0
    assert ap_r40(prec) == 0.0 and ap_r11(prec) == pytest.approx(100 / 11)


# ---- a plain transcription of the devkit rules (no numba, no flat arrays) to cross-check ----

MIN_H, MAX_OCC, MAX_TR = (40, 25, 25), (0, 1, 2), (0.15, 0.3, 0.5)


def _reference_ap(gts, dets, sims, level, min_overlap=0.7):
    def flags(g, d):
        ig = []
        for o in g:
            n = o["name"].lower()
            valid = 1 if n == "car" else (0 if n == "van" else -1)
            h = o["bbox"][3] - o["bbox"][1]
            ignore = o["occ"] > MAX_OCC[level] or o["trunc"] > MAX_TR[level] or h <= MIN_H[level]
            ig.append(0 if valid == 1 and not ignore else (1 if valid == 0 or valid == 1 else -1))
        idt = []
        for o in d:
            h = int(abs(o["bbox"][1] - o["bbox"][3]))
            idt.append(1 if h < MIN_H[level] else (0 if o["name"].lower() == "car" else -1))
        return ig, idt

    def stats(g, d, s, ig, idt, compute_fp, thresh):
        assigned = [False] * len(d)
        tp = fp = fn = 0
        v = []
        for i in range(len(g)):
            if ig[i] == -1:
                continue
            det_idx, valid, max_ov, ign = -1, None, 0.0, False
            for j in range(len(d)):
                if idt[j] == -1 or assigned[j] or (compute_fp and d[j]["score"] < thresh):
                    continue
                ov = s[j][i]
                if not ov > min_overlap:
                    continue
                if not compute_fp:
                    if valid is None or d[j]["score"] > valid:
                        det_idx, valid = j, d[j]["score"]
                elif (ov > max_ov or ign) and idt[j] == 0:
                    max_ov, det_idx, valid, ign = ov, j, 1, False
                elif valid is None and idt[j] == 1:
                    det_idx, valid, ign = j, 1, True
            if valid is None:
                fn += ig[i] == 0
            elif ig[i] == 1 or idt[det_idx] == 1:
                assigned[det_idx] = True
            else:
                tp += 1
                v.append(d[det_idx]["score"])
                assigned[det_idx] = True
        if compute_fp:
            fp = sum(1 for j in range(len(d)) if not (assigned[j] or idt[j] != 0 or d[j]["score"] < thresh))
        return tp, fp, fn, v

    n_gt, scores, fl = 0, [], []
    for g, d, s in zip(gts, dets, sims):
        ig, idt = flags(g, d)
        fl.append((ig, idt))
        n_gt += ig.count(0)
        scores += stats(g, d, s, ig, idt, False, 0)[3]
    prec = np.zeros(41)
    if n_gt == 0:
        return prec
    thr = list(score_thresholds(np.array(scores, float), n_gt))
    for t_i, t in enumerate(thr):
        tp = fp = 0
        for (g, d, s), (ig, idt) in zip(zip(gts, dets, sims), fl):
            a, b, _, _ = stats(g, d, s, ig, idt, True, t)
            tp, fp = tp + a, fp + b
        prec[t_i] = tp / (tp + fp) if tp + fp else 0.0
    for i in range(len(thr)):
        prec[i] = prec[i:].max()
    return prec


name_st = st.sampled_from(["Car", "Car", "Car", "Van", "Pedestrian"])
obj_st = st.fixed_dictionaries(dict(
    name=name_st, x=st.integers(-3, 3).map(float), z=st.integers(8, 14).map(float),
    ry=st.sampled_from([0.0, 0.1, 1.5]), h=st.sampled_from([24.0, 30.0, 45.0]),
    occ=st.integers(0, 2), trunc=st.sampled_from([0.0, 0.2, 0.4]),
    score=st.integers(1, 999).map(lambda s: s / 1000)))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.lists(obj_st, max_size=4), st.lists(obj_st, max_size=5)), min_size=1, max_size=5))
def test_property_matches_plain_transcription(frames_spec):
    from cornerpoint3d.geometry.iou import bev_iou

    gts, dets, sims = [], [], []
    for g_spec, d_spec in frames_spec:
        g = [obj(o["name"], o["x"], o["z"], ry=o["ry"], bbox=(0, 0, 10, o["h"]), occ=o["occ"], trunc=o["trunc"])
             for o in g_spec]
        d = [obj(o["name"], o["x"] + 0.3, o["z"], ry=o["ry"], bbox=(0, 0, 10, o["h"]), score=o["score"])
             for o in d_spec]
        gb = np.array([[o["x"], o["z"], o["l"], o["w"], o["ry"]] for o in g]).reshape(-1, 5)
        db = np.array([[o["x"], o["z"], o["l"], o["w"], o["ry"]] for o in d]).reshape(-1, 5)
        sims.append(bev_iou(db, gb))
        gts.append(g)
        dets.append(d)
    res = ev(gts, dets, repeat=1, metrics=("bev",))
    for level, name in enumerate(("easy", "moderate", "hard")):
        ref = _reference_ap(gts, dets, sims, level)
        np.testing.assert_allclose(res.precision["Car"]["bev"][name], ref, atol=1e-12)


def test_released_cs_bev_uses_the_kernels_own_overlap():
    # reference row 5: same z and ry, 0.3 m lateral shift. Exact CS-BEV 0.8163/1.6536 = 0.494 < 0.5,
    # the released kernel's overlap gives 0.9421/1.6536 = 0.570 > 0.5 (3D IoU 0.816 passes the gate).
    # camera BEV (x, z, l, w, ry) = (-5, 12, 4, 2, 0.2): obj() takes l, w and ry directly.
    gt = [obj("Car", -5.0, 12.0, l=4.0, w=2.0, ry=0.2)]
    det = [obj("Car", -5.3, 12.0, l=4.0, w=2.0, ry=0.2, score=0.9)]
    paper = ev([gt], [det], metrics=("cs_bev",), cs_definition="paper")
    released = ev([gt], [det], metrics=("cs_bev",), cs_definition="released")
    assert paper.ap["Car"]["cs_bev"]["R40"]["moderate"] == 0.0
    assert released.ap["Car"]["cs_bev"]["R40"]["moderate"] == pytest.approx(100.0)
