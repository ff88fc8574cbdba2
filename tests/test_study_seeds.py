"""Training seeds in a study: one run per seed, the seed mean and spread in the report, the rule
a comparison of several seeds holds by; and `study list`'s commands running on a fresh folder."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cornerpoint3d.config_compose import override_text
from cornerpoint3d.errors import InputError
from cornerpoint3d.study import runner
from cornerpoint3d.study.report import HOLDS, NOISE, OPPOSITE, build_report, seed_direction
from cornerpoint3d.study.spec import load_study

from test_study import ROOT, _spec, tiny_config  # noqa: F401  (fixture)


def test_a_spec_without_seeds_plans_the_paper_study_as_before(monkeypatch):
    """configs/studies/paper.yaml: the same runs, ids, overrides and train / test commands as the
    plan recorded without training seeds (tests/data/paper_study_plan.json). A run id ends in the
    hash of the run's whole effective config, so a new config key (even at its default) changes
    the ids planned without checkpoints and the record is then written anew; with the shipped
    checkpoints every run still takes its checkpoint's id (the test below)."""
    monkeypatch.chdir(ROOT)
    before = json.loads((ROOT / "tests" / "data" / "paper_study_plan.json").read_text())
    spec = load_study("configs/studies/paper.yaml")
    out = Path("runs/study_paper")
    planned = runner.plan(spec, out, shipped=None)
    assert spec.seed_groups == {}
    assert {n: {"id": p.run_id, "overrides": [override_text(o) for o in p.overrides]}
            for n, p in planned.items()} == before["runs"]
    assert [list(e) for e in spec.evaluations()] == before["evaluations"]
    assert spec.training_order() == before["training_order"]
    assert [c for c in runner.commands(spec, out, shipped=None) if c.split()[1] in ("train", "test")] == \
        before["commands"]



def test_every_run_of_the_paper_study_is_a_shipped_checkpoint(monkeypatch):
    """The published checkpoints stay the paper study's runs whatever keys the config schema gains
    (their stored configs are read through today's schema, as the spec's runs are)."""
    monkeypatch.chdir(ROOT)
    planned = runner.plan(load_study("configs/studies/paper.yaml"), Path("runs/study_paper"), Path("checkpoints"))
    assert [n for n, p in planned.items() if p.shipped is None] == []

def _seeded_spec(tmp_path: Path, config: Path, base_seeds: str = "[0, 1, 2]", edge_seeds: str = "[0, 1, 2]") -> Path:
    from test_engine_stage_two import _stage_two_config

    edge = _stage_two_config(tmp_path, config)
    body = (f"  edge: {{config: {edge}, source: src, first_stage: base, seeds: {edge_seeds}}}\n"
            f"  solo: {{config: {config}, source: src}}")
    path = _spec(tmp_path, config, body, "  - {name: e, title: edge, target: tgt, rows: [base, edge], "
                                         "baselines: {edge: base}}")
    path.write_text(path.read_text().replace(f"  base: {{config: {config}, source: src}}",
                                             f"  base: {{config: {config}, source: src, seeds: {base_seeds}}}"))
    return path


def test_seeds_expand_a_run_into_one_run_per_seed(tmp_path, tiny_config):
    spec = load_study(_seeded_spec(tmp_path, tiny_config))
    assert spec.members("base") == ("base", "base@seed1", "base@seed2")  # the config's seed (0) keeps the name
    assert spec.members("edge") == ("edge", "edge@seed1", "edge@seed2") and spec.members("ros") == ("ros",)
    assert [spec.runs[m].first_stage for m in spec.members("edge")] == ["base", "base@seed1", "base@seed2"]
    planned = runner.plan(spec, tmp_path / "out", shipped=None)
    plain = runner.plan(load_study(_spec(tmp_path, tiny_config)), tmp_path / "out", shipped=None)
    assert planned["base"].run_id == plain["base"].run_id  # the config's own seed: today's run, folder and id
    assert planned["base"].overrides == plain["base"].overrides
    assert planned["base@seed1"].folder.name.startswith("base@seed1-")
    assert len({planned[m].weights_hash for m in spec.members("base")}) == 3
    assert planned["base@seed2"].overrides[-1] == (("train", "seed"), 2)
    listed = runner.commands(spec, tmp_path / "out", shipped=None)
    trains = [c for c in listed if c.split()[1] == "train"]
    assert len(trains) == 3 + 3 + 1  # base x3, edge x3, ros (solo shares base's weights but no table tests it)
    seed2 = next(c for c in trains if "edge@seed2-" in c.split("--out ")[1].split()[0])
    assert "--set train.seed=2" in seed2 and f"--init {planned['base@seed2'].checkpoint}" in seed2
    assert all(trains.index(c) > trains.index(t) for c in trains if "--init" in c
               for t in trains if c.split("--init ")[1].split()[0].startswith(t.split("--out ")[1].split()[0]))
    tests = [c for c in listed if c.split()[1] == "test"]
    assert len(tests) == 3 + 1 + 3  # each seed on the table's target: t (base x3, ros), e (edge x3; base shared)
    assert spec.evaluations()[:3] == [("base", "tgt"), ("base@seed1", "tgt"), ("base@seed2", "tgt")]


@pytest.mark.parametrize("base, edge, message", [
    ("[0, 1]", "[0, 1, 2]", "a second stage and its first stage"), ("[0, 0]", "[0]", "lists a seed twice"),
    ("[]", "[0]", "non-empty list"), ("[0, -1]", "[0, -1]", "non-negative")])
def test_bad_seeds_are_refused(tmp_path, tiny_config, base, edge, message):
    with pytest.raises(InputError, match=message):
        load_study(_seeded_spec(tmp_path, tiny_config, base, edge))


def test_a_sweep_takes_runs_of_one_seed(tmp_path, tiny_config):
    path = _seeded_spec(tmp_path, tiny_config)
    path.write_text(path.read_text() + "sweeps:\n  - {name: s, title: s, parameter: p, runs: [base], "
                                       "targets: {src: 1, tgt: 2}}\n")
    with pytest.raises(InputError, match="a sweep takes runs of one training seed"):
        load_study(path)


@pytest.mark.parametrize("paper, diff, pairs, expected", [
    (+2.0, (1.0, 0.5, 1.5), [0.4, 1.2, 0.9, 2.0], HOLDS),
    (+2.0, (1.0, 0.5, 1.5), [0.4, 1.2, -0.1, 2.0], NOISE),  # the seeds disagree
    (+2.0, (1.0, -0.5, 2.5), [0.4, 1.2, 0.9, 2.0], NOISE),  # within the frame noise
    (+2.0, (-1.0, -1.5, -0.5), [-0.4, -1.2], OPPOSITE),
    (+2.0, (-1.0, -1.5, -0.5), [-0.4, 0.0], NOISE),
    (-2.0, (-1.0, -1.5, -0.5), [-0.4, -1.2], HOLDS)])
def test_the_rule_a_comparison_of_several_seeds_holds_by(paper, diff, pairs, expected):
    value, low, high = diff
    assert seed_direction(paper, {"value": value, "low": low, "high": high}, pairs) == expected


def _fake_output(folder: Path, gt_text: dict, preds: dict) -> None:
    """A `test` output without a model: labels, predictions (KITTI label lines) and the JSON files."""
    for sub, texts in (("ground_truth", gt_text), ("predictions", preds)):
        (folder / sub).mkdir(parents=True, exist_ok=True)
        for frame, text in texts.items():
            (folder / sub / f"{frame}.txt").write_text(text)
    (folder / "summary.json").write_text(json.dumps({"protocol": "overall"}))
    (folder / "metrics.json").write_text(json.dumps({"protocol": "overall", "cs_definition": "paper"}))


def _car(x: float, y: float, score=None) -> str:
    """A KITTI label line of a car at (x, y) metres ahead / left of the camera-frame origin."""
    line = f"Car 0.00 0 0.0 0 0 50 50 1.5 1.6 3.9 {-y:.2f} 1.6 {x:.2f} 0.0"
    return line + ("" if score is None else f" {score:.3f}") + "\n"


def _hand_written_study(tmp_path: Path, tiny_config, first_label: str = ""):
    """A study of three rows of one or three seeds, each seed's test output written by hand
    (every frame's car found, or missed, per seed): its spec, folder, plan and rows' counts.
    ``first_label``: a line added to the first frame's labels."""
    spec_path = _seeded_spec(tmp_path, tiny_config, "[0, 1, 2]", "[0, 1, 2]")
    text = spec_path.read_text().split("tables:")[0] + """tables:
  - name: e
    title: edge
    target: tgt
    metrics: [bev]
    rows: [ros, base, edge]
    baselines: {base: ros, edge: base}
    paper: {ros: [10], base: [12], edge: [20]}
"""
    spec_path.write_text(text)
    spec = load_study(spec_path)
    out = tmp_path / "study"
    out.mkdir()
    (out / "study.json").write_text("{}")
    planned = runner.plan(spec, out, shipped=None)
    frames = [f"{i:06d}" for i in range(10)]
    gt = {f: _car(10 + i, 0) for i, f in enumerate(frames)}
    gt[frames[0]] += first_label
    # ros finds 5 of 10 cars, base's seeds 6, 7 and 8, edge's seeds 9, 10 and 7
    found = {"ros": [5], "base": [6, 7, 8], "edge": [9, 10, 7]}
    for row, counts in found.items():
        for member, n in zip(spec.members(row), counts):
            preds = {f: (_car(10 + i, 0, 0.9) if i < n else "") for i, f in enumerate(frames)}
            _fake_output(runner.test_folder(out, planned[member], "tgt"), gt, preds)
    return spec, out, planned, found


def test_the_report_of_a_study_of_several_seeds(tmp_path, tiny_config):
    """Known APs without training: so each seed's AP, their mean and the spread are known."""
    spec, out, planned, found = _hand_written_study(tmp_path, tiny_config)
    report = build_report(spec, out, shipped=None)
    rows = {r["run"]: r for r in report["tables"][0]["rows"]}
    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.evaluate import evaluate_kitti

    def ap(member: str) -> float:
        folder = runner.test_folder(out, planned[member], "tgt")
        got = evaluate_kitti(folder / "ground_truth", folder / "predictions",
                             EvalConfig(protocol="overall", classes=("Car",), metrics=("bev",)))
        return got.ap["Car"]["bev"]["R40"]["overall"]

    aps = {m: ap(m) for row in found for m in spec.members(row)}
    assert aps["base"] < aps["base@seed1"] < aps["base@seed2"] and aps["ros"] < aps["base"]
    base = rows["base"]
    assert "seeds" not in rows["ros"] and base["seeds"]["seeds"] == [0, 1, 2]
    assert base["seeds"]["ap"]["bev"] == [round(aps[m], 2) for m in spec.members("base")]
    assert base["seeds"]["min"]["bev"] == round(aps["base"], 2) and base["seeds"]["max"]["bev"] == round(
        aps["base@seed2"], 2)
    mean = np.mean([aps[m] for m in spec.members("base")])
    assert base["sim"]["bev"]["value"] == round(mean, 2)
    assert base["sim"]["bev"]["low"] <= base["sim"]["bev"]["value"] <= base["sim"]["bev"]["high"]
    assert abs(sum(base["precision"]["bev"][1:]) / 40 * 100 - mean) < 0.01  # the seeds' mean curve
    # the comparisons: one seed against three (3 pairs), three against three (9 pairs)
    assert base["seed_pairs"]["bev"] == [round(aps[m] - aps["ros"], 2) for m in spec.members("base")]
    edge = rows["edge"]
    pairs = edge["seed_pairs"]["bev"]
    assert len(pairs) == 9 and min(pairs) < 0  # edge's seed 2 finds fewer cars than base's seed 2 (7 < 8)
    edge_mean = np.mean([aps[m] for m in spec.members("edge")])
    assert edge["difference"]["bev"]["value"] == round(edge_mean - mean, 2)
    assert edge["claims"]["bev"] == NOISE  # one seed pair goes the other way
    assert base["claims"]["bev"] == (HOLDS if base["difference"]["bev"]["low"] > 0 else NOISE)
    from cornerpoint3d.study.render import to_csv, to_markdown

    md = to_markdown(report)
    assert f"seeds 3: {aps['base']:.1f}-{aps['base@seed2']:.1f}" in md
    head = to_csv(report["tables"][0]).splitlines()[0]
    assert head.endswith("bev_seeds_min,bev_seeds_max,gcs_median,matched_pairs,matched_matched_share,"
                         "matched_centre_median,matched_heading_median_deg,matched_heading_p90_deg,"
                         "matched_flipped_share,matched_length_mean,matched_width_mean,matched_sight_centre_median,"
                         "matched_near_surface_median")


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_typo_in_the_labels_is_reported_once_per_target(tmp_path, tiny_config, capsys, jobs):
    """Each of the 7 test outputs holds a copy of the target's labels, which name a `Cra`."""
    spec, out, planned, _ = _hand_written_study(tmp_path, tiny_config, _car(30, 5).replace("Car", "Cra", 1))
    build_report(spec, out, shipped=None, jobs=jobs)
    warned = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(warned) == 1 and "'Cra' x1" in warned[0] and "the labels of every test on tgt" in warned[0]


def test_one_seed_each_gives_the_usual_intervals():
    """bootstrap_mean_difference of one result set each is bootstrap_ap / bootstrap_difference."""
    from cornerpoint3d.metrics.bootstrap import bootstrap_ap, bootstrap_difference, bootstrap_mean_difference
    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.frameset import FrameSet
    from cornerpoint3d.metrics.synthetic import random_set

    ids = [str(i) for i in range(30)]
    (gts, dets), (_, other) = random_set(30, seed=1), random_set(30, seed=2)
    a, b = FrameSet.from_objects(ids, gts, dets), FrameSet.from_objects(ids, gts, other)
    cfg = EvalConfig(protocol="kitti", classes=("Car",))
    assert bootstrap_mean_difference([a], [], cfg, 20) == bootstrap_ap(a, cfg, 20)
    assert bootstrap_mean_difference([b], [a], cfg, 20) == bootstrap_difference(a, b, cfg, 20)


@pytest.mark.slow
def test_the_listed_commands_run_in_order_on_a_fresh_folder(tmp_path, tiny_config):
    """`study list` on a folder where nothing exists: the domains' generate steps, then the
    trainings (first stage first), then the tests; run one after the other, each succeeds, and
    the study then has nothing left to do."""
    from test_engine_stage_two import _stage_two_config

    edge = _stage_two_config(tmp_path, tiny_config)
    spec_path = _spec(tmp_path, tiny_config, f"  edge: {{config: {edge}, source: src, first_stage: base}}",
                      "  - {name: e, title: edge, target: tgt, rows: [base, edge], baselines: {edge: base}}")
    spec_path.write_text(spec_path.read_text().replace("augmentations:", f"""  tgt_high: {{root: {tmp_path / 'high'}, preset: kitti, frames: 6, seed: 3, val_fraction: 0.5,
             set: {{sensor.mount_height: 2.4}}}}
augmentations:""") + "  - {name: h, title: h, target: tgt_high, rows: [base]}\n")
    out = tmp_path / "study"
    exe = Path(sys.executable).parent / "cornerpoint3d"
    import cornerpoint3d

    # the steps run the package under test, wherever the interpreter would find another copy
    env = {**os.environ, "PYTHONPATH": str(Path(cornerpoint3d.__file__).resolve().parents[1])}
    listing = subprocess.run([str(exe), "study", "list", str(spec_path), "--out", str(out), "--no-shipped"],
                             capture_output=True, text=True, cwd=tmp_path, env=env)
    assert listing.returncode == 0, listing.stderr
    printed = listing.stdout.splitlines()
    steps = [shlex.split(line) for line in printed]
    assert [s[1] for s in steps] == ["sim", "sim", "study"] + ["train"] * 3 + ["test"] * 4 + ["study"]
    assert steps[5][steps[5].index("--out") + 1].startswith(str(out / "runs" / "edge-"))  # the second stage last
    for step in steps:
        step = [str(exe)] + step[1:] + (["--device", "cpu", "--threads", "1", "--processes", "1"]
                                        if step[1] == "train" else [])
        done = subprocess.run(step, capture_output=True, text=True, cwd=tmp_path, env=env)
        assert done.returncode == 0, (step, done.stderr[-2000:])
    assert runner.commands(load_study(spec_path), out, shipped=None) == []


def test_the_listed_commands_start_with_the_missing_domains(tmp_path, tiny_config):
    """`study list` first generates every domain a listed step reads that is not there as the spec
    describes it (frames and seed of its domain.json, every frame on disk), `sim generate` of the
    spec's values."""
    spec = load_study(_spec(tmp_path, tiny_config))
    listed = runner.commands(spec, tmp_path / "out", shipped=None)
    assert [shlex.split(c)[1:3] for c in listed[:2]] == [["sim", "generate"]] * 2
    assert shlex.split(listed[0])[3:] == ["--domain", "waymo", "--frames", "6", "--seed", "4", "--val-fraction",
                                          "0.5", "--out", str(tmp_path / "src"), "--no-progress"]
    assert [c.split()[1] for c in listed[2:]] == ["train"] * 2 + ["test"] * 2
    runner.ensure_domain(spec.domains["src"])
    assert "--out " + str(tmp_path / "tgt") in runner.commands(spec, tmp_path / "out", shipped=None)[0]
    assert sum("sim generate" in c for c in runner.commands(spec, tmp_path / "out", shipped=None)) == 1
    (tmp_path / "src" / "domain.json").write_text(json.dumps({"splits": {"train": 3, "val": 3}, "seed": 5}))
    assert sum("sim generate" in c for c in runner.commands(spec, tmp_path / "out", shipped=None)) == 2


def test_the_report_computes_its_intervals_in_processes_to_the_same_numbers(tmp_path, tiny_config, monkeypatch):
    from cornerpoint3d.metrics import bootstrap
    from cornerpoint3d.study import report as report_module

    spec, out, planned, _ = _hand_written_study(tmp_path, tiny_config)
    alone = build_report(spec, out, shipped=None)
    calls = report_module.interval_calls(spec, out, planned)
    # 3 rows' intervals and 2 comparisons, all of seeds but the one-seed row's
    assert [kind for kind, _ in calls] == ["ap", "seed_mean", "seed_mean", "seed_mean", "seed_mean"]
    prefetch = report_module._Intervals.prefetch

    def prefetch_then_forbid(self, calls, jobs):
        prefetch(self, calls, jobs)
        assert len(self._done) == 5
        for name in ("bootstrap_ap", "bootstrap_difference", "bootstrap_mean_difference"):
            monkeypatch.setattr(bootstrap, name, lambda *a, **k: pytest.fail("an interval not prefetched"))

    monkeypatch.setattr(report_module._Intervals, "prefetch", prefetch_then_forbid)
    assert build_report(spec, out, shipped=None, jobs=2) == alone


def test_the_report_computes_its_tables_and_pictures_in_processes_to_the_same_report(tmp_path, tiny_config,
                                                                                      monkeypatch):
    import dataclasses

    from cornerpoint3d.study import report as report_module

    spec, out, planned, _ = _hand_written_study(tmp_path, tiny_config)
    second = dataclasses.replace(spec.tables[0], name="e2", rows=("base", "edge"), baselines={"edge": "base"})
    spec = dataclasses.replace(spec, tables=spec.tables + (second,))
    alone, forked = tmp_path / "alone", tmp_path / "forked"
    for folder in (alone, forked):
        folder.mkdir()
    report = build_report(spec, out, alone, shipped=None)
    assert build_report(spec, out, forked, shipped=None, jobs=2) == report
    assert sorted(p.name for p in forked.iterdir()) == sorted(p.name for p in alone.iterdir())
    assert {"e__precision_recall.png", "e2__precision_recall.png", "e2__edge_vs_base.png"} <= {
        p.name for p in forked.iterdir()}
    table_result = report_module.table_result
    monkeypatch.setattr(report_module, "table_result", lambda *a: {**table_result(*a), "pid": os.getpid()})
    pids = {t["pid"] for t in build_report(spec, out, forked, shipped=None, jobs=2)["tables"]}
    assert os.getpid() not in pids
