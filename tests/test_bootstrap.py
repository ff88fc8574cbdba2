"""Bootstrap intervals over frames: a replicate's evaluation of its draw equals evaluating the drawn frames."""

from __future__ import annotations

import numpy as np
import pytest

from cornerpoint3d.metrics.bootstrap import bootstrap_ap, bootstrap_difference
from cornerpoint3d.metrics.config import EvalConfig
from cornerpoint3d.metrics.evaluate import evaluate_frames, prepare_evaluation
from cornerpoint3d.metrics.frameset import FrameSet
from cornerpoint3d.metrics.synthetic import random_set

CONFIG = EvalConfig(protocol="kitti", classes=("Car", "Pedestrian"))


@pytest.mark.parametrize("protocol", ["kitti", "overall"])
def test_a_draw_of_frames_gives_the_ap_of_the_drawn_frames(protocol):
    """Every class, metric and level: matching the prepared arrays' frames in the order of a draw
    with repeats gives exactly the AP of evaluating those frames from scratch (DontCare, ignored
    GTs and all)."""
    from cornerpoint3d.metrics.bootstrap import _all_ap

    config = EvalConfig(protocol=protocol, classes=("Car", "Pedestrian"))
    gts, dets = random_set(30, seed=4)
    ids = [f"{i:06d}" for i in range(30)]
    prep = prepare_evaluation(FrameSet.from_objects(ids, gts, dets), config)
    draw = np.random.default_rng(1).integers(0, 30, 30)
    assert len(set(draw.tolist())) < 30  # repeats
    got = _all_ap(prep, draw)
    direct = evaluate_frames([gts[i] for i in draw], [dets[i] for i in draw], config)
    for (cls, m, s, level), value in got.items():
        assert value == direct.ap[cls][m][s][level], (cls, m, s, level)
    assert any(v > 0 for v in got.values())


@pytest.mark.parametrize("protocol,ties", [("kitti", False), ("overall", False), ("kitti", True)])
def test_the_curves_of_many_draws_are_those_of_matching_each_draw(protocol, ties):
    """Every class, metric and level: the curves computed from each frame's steps equal the
    matching kernel's on the drawn frames value for value, for draws with repeats, a draw of
    fewer frames, and scores rounded so that detections tie within and across frames."""
    from cornerpoint3d.metrics.evaluate import curve_of
    from cornerpoint3d.metrics.frame_steps import draw_precision, frame_steps

    config = EvalConfig(protocol=protocol, classes=("Car", "Pedestrian"))
    gts, dets = random_set(40, seed=8)
    if ties:
        dets = [d.__class__(**{**d.__dict__, "score": np.round(d.score, 1)}) for d in dets]
    prep = prepare_evaluation(FrameSet.from_objects([str(i) for i in range(40)], gts, dets), config)
    rng = np.random.default_rng(2)
    draws = rng.integers(0, 40, size=(25, 40))
    draws[0] = np.arange(40)  # the whole set
    fewer = rng.integers(0, 40, size=(3, 12))
    checked = 0
    for cls in config.classes:
        for m in config.metrics:
            for level in prep.levels:
                ignored_gt, ignored_det = prep.flags[(cls, level)]
                steps = frame_steps(prep.gt_start, prep.det_start, ignored_gt, prep.dontcare, ignored_det,
                                    prep.score, *prep.candidates[(cls, m)])
                for batch in (draws, fewer):
                    got = draw_precision(steps, batch)
                    for row, draw in zip(got, batch):
                        want, _ = curve_of(prep, cls, m, level, draw)
                        assert np.array_equal(row, want), (cls, m, level, draw)
                        checked += int(want.any())
    assert checked > 100


def test_intervals_bracket_the_value_and_shrink_with_more_frames():
    gts, dets = random_set(60, seed=5)
    ids = [str(i) for i in range(60)]
    small = bootstrap_ap(FrameSet.from_objects(ids[:15], gts[:15], dets[:15]), CONFIG, replicates=200, seed=0)
    large = bootstrap_ap(FrameSet.from_objects(ids, gts, dets), CONFIG, replicates=200, seed=0)
    iv = large["Car"]["bev"]["R40"]["moderate"]
    assert iv.low <= iv.value <= iv.high and iv.std > 0
    assert large["Car"]["bev"]["R40"]["moderate"].std < small["Car"]["bev"]["R40"]["moderate"].std
    again = bootstrap_ap(FrameSet.from_objects(ids, gts, dets), CONFIG, replicates=200, seed=0)
    assert again == large  # seeded


def test_one_level_gives_that_level_of_the_full_bootstrap_exactly():
    gts, dets = random_set(40, seed=7)
    ids = [str(i) for i in range(40)]
    fs = FrameSet.from_objects(ids, gts, dets)
    full = bootstrap_ap(fs, CONFIG, replicates=50, seed=3)
    moderate = bootstrap_ap(fs, CONFIG, replicates=50, seed=3, levels=["moderate"])
    for m in CONFIG.metrics:
        assert set(moderate["Car"][m]["R40"]) == {"moderate"}
        assert moderate["Car"][m]["R40"]["moderate"] == full["Car"][m]["R40"]["moderate"]
    worse = FrameSet.from_objects(ids, gts, [d if i % 3 else d.__class__(**{
        **d.__dict__, **{k: v[:0] for k, v in d.__dict__.items() if isinstance(v, np.ndarray)}})
        for i, d in enumerate(dets)])
    diff_full = bootstrap_difference(fs, worse, CONFIG, replicates=50, seed=3)
    diff_hard = bootstrap_difference(fs, worse, CONFIG, replicates=50, seed=3, levels=["hard"])
    assert diff_hard["Car"]["bev"]["R11"] == {"hard": diff_full["Car"]["bev"]["R11"]["hard"]}
    with pytest.raises(ValueError, match="unknown levels"):
        bootstrap_ap(fs, CONFIG, replicates=10, levels=["overall"])


def test_paired_difference_of_a_set_with_itself_is_exactly_zero_and_a_worse_set_is_resolved():
    gts, dets = random_set(60, seed=6)
    ids = [str(i) for i in range(60)]
    fs = FrameSet.from_objects(ids, gts, dets)
    same = bootstrap_difference(fs, fs, CONFIG, replicates=100)
    iv = same["Car"]["3d"]["R40"]["moderate"]
    assert iv.value == iv.low == iv.high == 0.0 and iv.contains_zero
    # B: every other frame loses all its detections -> recall and AP fall, beyond the noise
    worse = [d if i % 2 else d.__class__(**{**d.__dict__, **{k: v[:0] for k, v in d.__dict__.items()
                                                              if isinstance(v, np.ndarray)}})
             for i, d in enumerate(dets)]
    diff = bootstrap_difference(fs, FrameSet.from_objects(ids, gts, worse), CONFIG, replicates=200)
    iv = diff["Car"]["bev"]["R40"]["moderate"]
    assert iv.value < 0 and iv.high < 0 and not iv.contains_zero
    with pytest.raises(ValueError, match="same frames"):
        bootstrap_difference(fs, FrameSet.from_objects(ids[::-1], gts[::-1], dets[::-1]), CONFIG, replicates=10)


def test_eval_and_compare_commands_write_the_intervals(tmp_path, capsys):
    import json
    from pathlib import Path

    from cornerpoint3d.commands.main import main

    ex = Path(__file__).resolve().parents[1] / "src/cornerpoint3d/examples/kitti_small"
    common = ["--gt", str(ex / "label_2"), "--split", str(ex / "val.txt")]
    assert main(["eval", "--pred", str(ex / "pred_a"), *common, "--classes", "Car", "--bootstrap", "50",
                 "--json", str(tmp_path / "a.json")]) == 0
    report = json.loads((tmp_path / "a.json").read_text())
    iv = report["bootstrap"]["intervals"]["Car"]["bev"]["R40"]["moderate"]
    assert iv["value"] == report["results"]["Car"]["bev"]["R40"]["moderate"] and iv["low"] <= iv["value"] <= iv["high"]
    assert main(["eval", "compare", str(ex / "pred_a"), str(ex / "pred_b"), *common, "--bootstrap", "50",
                 "--json", str(tmp_path / "c.json")]) == 0
    diff = json.loads((tmp_path / "c.json").read_text())["ap_difference"]["intervals"]["Car"]["3d"]["R40"]
    assert set(diff) == {"easy", "moderate", "hard"}
    assert "paired bootstrap" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["eval", "--pred", str(ex / "pred_a"), *common, "--bootstrap", "1"])
