"""Studies: spec checking, run identities and reuse, commands, and a tiny study end to end."""

from __future__ import annotations

import json
import os
import shlex
import shutil
from pathlib import Path

import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.errors import InputError
from cornerpoint3d.study import runner
from cornerpoint3d.study.report import HOLDS, NOISE, OPPOSITE, _direction, build_report
from cornerpoint3d.study.spec import load_study

from test_engine_cli import _tiny_config

ROOT = Path(__file__).resolve().parents[1]


def _spec(tmp_path: Path, config: Path, body: str = "", tables: str = "") -> Path:
    text = f"""
name: tiny
bootstrap: 20
domains:
  src: {{root: {tmp_path / 'src'}, preset: waymo, frames: 6, seed: 4, val_fraction: 0.5}}
  tgt: {{root: {tmp_path / 'tgt'}, preset: kitti, frames: 24, seed: 3, val_fraction: 0.5}}
augmentations:
  ros: {{data.augmentation.ros_range: [0.7, 0.95]}}
runs:
  base: {{config: {config}, source: src}}
  ros: {{config: {config}, source: src, augmentation: ros}}
{body}
tables:
  - name: t
    title: tiny
    target: tgt
    rows: [base, ros]
    baselines: {{ros: base}}
    paper: {{base: [10, 5, 4, 3], ros: [20, 6, 5, 2]}}
{tables}
"""
    path = tmp_path / "study.yaml"
    path.write_text(text)
    return path


@pytest.fixture
def tiny_config(tmp_path) -> Path:
    return _tiny_config(tmp_path, tmp_path / "src")


def test_a_spec_reads_with_its_evaluations_and_training_order(tmp_path, tiny_config):
    spec = load_study(_spec(tmp_path, tiny_config))
    assert spec.evaluations() == [("base", "tgt"), ("ros", "tgt")]
    assert spec.runs["ros"].overrides == ()
    assert spec.augmentations["ros"] == ((("data", "augmentation", "ros_range"), [0.7, 0.95]),)
    assert spec.tables[0].paper["ros"] == {"bev": 20.0, "3d": 6.0, "cs_bev": 5.0, "cs_abs": 2.0}


@pytest.mark.parametrize("body, tables, message", [
    ("  bad: {config: x.yaml, source: src}", "", r"runs\.bad\.config: no such file"),
    ("  bad: {config: CFG, source: elsewhere}", "", r"runs\.bad\.source: names no domain"),
    ("  bad: {config: CFG, source: src, augmentation: sn}", "", r"runs\.bad\.augmentation: names no augmentation"),
    ("  bad: {config: CFG, source: src, first_stage: nope}", "", r"runs\.bad\.first_stage: names no run"),
    ("  bad: {config: CFG, source: src, colour: red}", "", r"runs\.bad\.colour: unknown key"),
    ("  bad: {config: CFG, source: src, iterations: many}", "", r"runs\.bad\.iterations: must be int"),
    ("  bad: {config: CFG, source: src, release: ../up.pt}", "", r"runs\.bad\.release: must be a file name ending"),
    ("  bad: {config: CFG, source: src, release: model.pth}", "", r"runs\.bad\.release: must be a file name ending"),
    ("  bad: {config: CFG, source: src, release: ros.pt}", "", r"runs\.bad: publishes to ros\.pt, as runs\.ros"),
    ("", "  - {name: u, title: u, target: tgt, rows: [base, ros], baselines: {base: ros}}",
     r"tables\[1\]\.baselines: base -> ros: both must be rows of the table, the baseline first"),
    ("", "  - {name: u, title: u, target: tgt, rows: [base], paper: {base: [1, 2]}}",
     r"tables\[1\]\.paper\.base: needs 4 values"),
    ("", "  - {name: u, title: u, target: tgt, rows: [base], metrics: [iou]}", r"tables\[1\]\.metrics: unknown metric"),
    ("", "  - {name: t, title: u, target: tgt, rows: [base]}", r"tables, sweeps, heatmaps, gcs_panels: two share"),
    ("", "gcs_panels:\n  - {name: g, title: g, panels: [[u, ros]]}", r"gcs_panels\[0\]\.panels\[0\]: 'u' names no table"),
    ("", "gcs_panels:\n  - {name: g, title: g, panels: [[t, base]]}",
     r"gcs_panels\[0\]\.panels\[0\]: 'base' is not a compared row of table t"),
    ("", "gcs_panels:\n  - {name: g, title: g, panels: [t, ros]}", r"gcs_panels\[0\]\.panels\[0\]: must be \[table, row\]"),
    ("", "gcs_panels:\n  - {name: g, title: g, panels: [[t, ros]], labels: {t/base: x}}",
     r"gcs_panels\[0\]\.labels\.t/base: names no panel"),
    ("", "heatmaps:\n  - {name: h, title: h, target: tgt, runs: [nope]}", r"heatmaps\[0\]\.runs: 'nope' names no run"),
    ("", "heatmaps:\n  - {name: h, title: h, target: tgt, runs: [base], frames: 0}", r"heatmaps\[0\]\.frames: must be 1"),
])
def test_a_bad_spec_names_the_file_and_the_key(tmp_path, tiny_config, body, tables, message):
    path = _spec(tmp_path, tiny_config, body.replace("CFG", str(tiny_config)), tables)
    with pytest.raises(InputError, match=message) as err:
        load_study(path)
    assert str(path) in str(err.value)


def test_a_run_publishes_to_its_release_name_and_its_other_seeds_to_their_own(tmp_path, tiny_config):
    """``release`` names the file of the run (of a ``seeds`` run: the one of the config's own seed)."""
    body = (f"  named: {{config: {tiny_config}, source: src, release: named_model.pt, seeds: [0, 1]}}\n"
            f"  named-two: {{config: {tiny_config}, source: src, first_stage: named, seeds: [0, 1]}}")
    spec = load_study(_spec(tmp_path, tiny_config, body))
    from cornerpoint3d.engine.config import load_experiment

    assert load_experiment(tiny_config).train.seed == 0  # the config's own seed: the run "named" itself
    assert spec.runs["named"].release == "named_model.pt" and spec.runs["named@seed1"].release is None
    assert spec.runs["base"].release is None and spec.runs["named-two@seed1"].first_stage == "named@seed1"
    assert spec.stages("named-two@seed1") == ["named-two@seed1", "named@seed1"] and spec.stages("base") == ["base"]


def test_first_stages_that_form_a_cycle_are_refused(tmp_path, tiny_config):
    body = (f"  a: {{config: {tiny_config}, source: src, first_stage: b}}\n"
            f"  b: {{config: {tiny_config}, source: src, first_stage: a}}")
    with pytest.raises(InputError, match="cycle"):
        load_study(_spec(tmp_path, tiny_config, body))


def test_a_run_id_follows_what_shapes_the_weights_only(tmp_path, tiny_config):
    spec = load_study(_spec(tmp_path, tiny_config, f"  same: {{config: {tiny_config}, source: src, set: {{}}}}\n"
                                                    f"  longer: {{config: {tiny_config}, source: src, iterations: 3}}"))
    planned = runner.plan(spec, tmp_path / "out", shipped=None)
    ids = {n: p.run_id.rsplit("-", 1)[1] for n, p in planned.items()}
    assert ids["base"] == ids["same"]  # another name, same weights: the same hash, one training run
    assert planned["same"].folder == planned["base"].folder
    assert len({ids["base"], ids["ros"], ids["longer"]}) == 3
    assert runner.plan(spec, tmp_path / "elsewhere", shipped=None)["ros"].run_id == planned["ros"].run_id


def test_runs_that_differ_at_test_time_only_share_their_training(tmp_path, tiny_config):
    body = f"  decoded: {{config: {tiny_config}, source: src, test_set: {{model.head.vote_radius: 0}}}}"
    spec = load_study(_spec(tmp_path, tiny_config, body, "  - {name: u, title: u, target: tgt, rows: [decoded]}"))
    planned = runner.plan(spec, tmp_path / "out", shipped=None)
    assert planned["decoded"].folder == planned["base"].folder
    assert runner.test_folder(tmp_path, planned["decoded"], "tgt") != runner.test_folder(tmp_path, planned["base"], "tgt")
    listed = runner.commands(spec, tmp_path / "out", shipped=None)
    assert sum(c.startswith("cornerpoint3d train") for c in listed) == 2  # base (= decoded) and ros
    assert any("--set model.head.vote_radius=0" in c for c in listed if c.startswith("cornerpoint3d test"))


def test_a_two_stage_run_needs_its_first_stage(tmp_path, tiny_config):
    from test_engine_stage_two import _stage_two_config

    edge = _stage_two_config(tmp_path, tiny_config)
    spec = load_study(_spec(tmp_path, tiny_config, f"  edge: {{config: {edge}, source: src}}"))
    with pytest.raises(InputError, match="runs.edge: a two-stage config needs first_stage"):
        runner.plan(spec, tmp_path / "out", shipped=None)


@pytest.mark.parametrize("paper, low, high, expected", [
    (+2.0, 0.5, 3.0, HOLDS), (-2.0, -3.0, -0.5, HOLDS), (+2.0, -3.0, -0.5, OPPOSITE), (+2.0, -0.5, 3.0, NOISE)])
def test_the_direction_of_a_claim(paper, low, high, expected):
    assert _direction(paper, {"value": (low + high) / 2, "low": low, "high": high}) == expected


def test_the_shipped_study_recognises_the_shipped_checkpoints(monkeypatch):
    """The six-model study's runs are the shipped checkpoints (no training to list), the EdgeHead
    stages recognised through the first stage their stored config starts from."""
    monkeypatch.chdir(ROOT)
    planned = runner.plan(load_study("configs/studies/shipped.yaml"), Path("runs/study"))
    for name in ("second", "centerpoint", "cornerpoint3d", "second-edgehead", "centerpoint-edgehead",
                 "cornerpoint3d-edge"):
        assert planned[name].shipped == Path(f"checkpoints/{name}_sim-waymo.pt"), name


@pytest.mark.slow
def test_a_tiny_study_runs_resumes_reuses_and_reports(tmp_path, tiny_config, capsys):
    from test_engine_stage_two import _stage_two_config

    edge = _stage_two_config(tmp_path, tiny_config)
    body = f"  edge: {{config: {edge}, source: src, first_stage: base}}"
    tables = ("  - {name: e, title: edge, target: src, rows: [base, edge], baselines: {edge: base}}\n"
              "sweeps:\n"
              "  - {name: mount, title: mounting height, parameter: mounting height (m), runs: [base],\n"
              "     targets: {tgt: 1.73, tgt_high: 2.4}, metrics: [bev, cs_abs]}\n"
              "heatmaps:\n"
              "  - {name: heat, title: corner heatmaps, target: tgt, runs: [base, ros], frames: 2,\n"
              "     labels: {ros: with ROS}}\n"
              "gcs_panels:\n"
              "  - {name: gcs, title: G_cs panels, panels: [[t, ros], [e, edge]], columns: 2, labels: {e/edge: E}}")
    spec_path = _spec(tmp_path, tiny_config, body, tables)
    text = spec_path.read_text().replace("augmentations:", f"""  tgt_high: {{root: {tmp_path / 'tgt_high'}, preset: kitti, frames: 24, seed: 3, val_fraction: 0.5,
             set: {{sensor.mount_height: 2.4}}}}
augmentations:""")
    spec_path.write_text(text)
    out = tmp_path / "study"
    listed = runner.commands(load_study(spec_path), out, shipped=None)
    assert [c.split()[1] for c in listed] == ["sim", "sim", "study"] + ["train"] * 3 + ["test"] * 5
    assert "--init" in listed[5]  # the second stage, after its first stage, starts from base's checkpoint

    args = ["study", "run", str(spec_path), "--out", str(out), "--no-shipped", "--device", "cpu",
            "--processes", "1", "--threads", "1"]
    assert main(args) == 0
    assert (tmp_path / "src" / "domain.json").is_file() and (tmp_path / "tgt" / "domain.json").is_file()
    high = json.loads((tmp_path / "tgt_high" / "domain.json").read_text())
    low = json.loads((tmp_path / "tgt" / "domain.json").read_text())
    assert high["sensor"]["mount_height"] == 2.4 and low["sensor"]["mount_height"] == 1.73
    assert runner.commands(load_study(spec_path), out, shipped=None) == []
    record = json.loads((out / "study.json").read_text())
    assert set(record["runs"]) == {"base", "ros", "edge"}
    # a rerun trains and tests nothing: every step is found done
    stamp = {p: p.stat().st_mtime_ns for p in out.rglob("metrics.json")}
    capsys.readouterr()
    assert main(args) == 0
    assert "train" not in capsys.readouterr().out.replace("study: done", "")
    assert {p: p.stat().st_mtime_ns for p in out.rglob("metrics.json")} == stamp

    report_dir = tmp_path / "report"
    assert main(["study", "report", str(out), "--out", str(report_dir), "--no-shipped"]) == 0
    report = json.loads((report_dir / "report.json").read_text())
    rows = {r["run"]: r for r in report["tables"][0]["rows"]}
    assert rows["ros"]["baseline"] == "base" and set(rows["ros"]["claims"]) == {"bev", "3d", "cs_bev", "cs_abs"}
    for m, d in rows["ros"]["difference"].items():
        assert d["low"] <= d["value"] <= d["high"]
        assert d["within_noise"] == (d["low"] <= 0 <= d["high"])
    assert sum(report["claims"].values()) == 4
    # what training took: each trained model once, its time the one its run logged
    from cornerpoint3d.engine.run_log import training_seconds

    planned_now = runner.plan(load_study(spec_path), out, None)
    trained = {r["run"]: r for r in report["training"]["runs"]}
    assert set(trained) == {"base", "ros", "edge"} and report["training"]["unrecorded"] == []
    for name, r in trained.items():
        assert r["seconds"] == training_seconds(planned_now[name].folder) and r["seconds"] > 0
    assert report["training"]["total_seconds"] == round(sum(r["seconds"] for r in trained.values()), 1)
    md = (report_dir / "report.md").read_text()
    assert "Training: 3 trained models" in md
    assert "| base | " in md and "(paper 10.0)" in md and "| diff vs base (paired) |" in md.replace("  diff", "diff")
    page = (report_dir / "index.html").read_text()
    assert "<table id='t'>" in page and "<table id='e'>" in page
    assert "id='training'" in page
    assert (report_dir / "t.csv").read_text().splitlines()[0].startswith("model,run_id,frames,bev_sim")
    # each row's matched cars and their errors: in the JSON, the CSV, the page and the Markdown
    from cornerpoint3d.study.render import has_opposite_claim
    from cornerpoint3d.study.report import _load
    from cornerpoint3d.metrics.gcs_analysis import matched_gaps

    base_matched = matched_gaps(_load(runner.test_folder(out, runner.plan(load_study(spec_path), out, None)["base"],
                                                         "tgt")).frames, "Car")
    # (the tiny model may match no car; the figures themselves are tested in test_pair_errors.py)
    assert rows["base"]["errors"]["pairs"] == len(base_matched.gap) and base_matched.num_gt > 0
    assert rows["base"]["errors"]["matched_share"] == round(len(base_matched.gap) / base_matched.num_gt, 4)
    assert "matched_pairs" in (report_dir / "t.csv").read_text().splitlines()[0]
    assert "<table id='t__errors'>" in page and md.count("Where the boxes differ") == len(report["tables"])
    sweep = report["sweeps"][0]
    assert [p["value"] for p in sweep["points"]] == [1.73, 2.4] and set(sweep["points"][0]["runs"]) == {"base"}
    assert (report_dir / sweep["figure"]).is_file() and (report_dir / "mount.csv").is_file()
    assert "<table id='mount'>" in page and "## mounting height" in md
    # the same report from the metrics library: a row's AP equals `eval` on its test output
    base_test = runner.test_folder(out, runner.plan(load_study(spec_path), out, None)["base"], "tgt")
    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.metrics.evaluate import evaluate_kitti

    direct = evaluate_kitti(base_test / "ground_truth", base_test / "predictions", EvalConfig(classes=("Car",)))
    assert rows["base"]["sim"]["bev"]["value"] == round(direct.ap["Car"]["bev"]["R40"]["moderate"], 2)
    # the precision-recall curves: the evaluator's, whose R40 mean is the row's AP, drawn per table
    for r in rows.values():
        for m, curve in r["precision"].items():
            assert len(curve) == 41 and all(a >= b - 1e-9 for a, b in zip(curve, curve[1:]))  # interpolated
            assert abs(sum(curve[1:]) / 40 * 100 - r["sim"][m]["value"]) < 0.01, (r["run"], m)
    pr = report["tables"][0]["pr_figure"]
    assert (report_dir / pr).is_file() and pr in md and pr in page
    # the generated blocks: the full tables on a results page, one table on a front page (--readme twice),
    # each rewritten between its markers, the rest of each file untouched
    results, readme = tmp_path / "results.md", tmp_path / "README.md"
    begin = "<!-- study report tiny: generated by `cornerpoint3d study report --readme`, do not edit -->"
    results.write_text(f"intro\n{begin}\nstale\n<!-- end of study report tiny -->\noutro\n")
    h_begin = ("<!-- study headline tiny: tables e; generated by `cornerpoint3d study report --readme`, "
               "do not edit -->")
    readme.write_text(f"front\n{h_begin}\nstale\n<!-- end of study headline tiny -->\nend\n")
    assert main(["study", "report", str(out), "--out", str(report_dir), "--no-shipped",
                 "--readme", str(results), "--readme", str(readme)]) == 0
    text = results.read_text()
    assert text.startswith(f"intro\n{begin}\n") and text.endswith("<!-- end of study report tiny -->\noutro\n")
    assert "stale" not in text and "#### tiny" in text and "| base | " in text and "![" not in text
    assert ("Where the boxes differ" in text) == any(has_opposite_claim(t) for t in report["tables"])
    front = readme.read_text()
    assert front.startswith(f"front\n{h_begin}\n") and front.endswith("<!-- end of study headline tiny -->\nend\n")
    assert "stale" not in front and "#### edge" in front and "#### tiny" not in front
    headline = front.split(h_begin + "\n")[1].split("<!-- end of study headline")[0]
    assert headline.split("#### edge")[1] in text  # the same table, as the full block writes it
    readme.write_text("no markers\n")
    capsys.readouterr()
    assert main(["study", "report", str(out), "--out", str(report_dir), "--no-shipped",
                 "--readme", str(results), "--readme", str(readme)]) != 0
    assert "marker lines" in capsys.readouterr().err and readme.read_text() == "no markers\n"
    assert results.read_text() == text  # one bad file: none is rewritten
    heat = report["heatmaps"][0]
    val = (tmp_path / "tgt" / "ImageSets" / "val.txt").read_text().split()
    assert heat["frames"] == val[:2] and [r["label"] for r in heat["runs"]] == ["base", "with ROS"]
    for r in heat["runs"]:
        assert len(r["pictures"]) == 2 and all((report_dir / p).is_file() for p in r["pictures"])
        assert all(p in page and p in md for p in r["pictures"])
    assert "<table id='heat'>" in page
    # the G_cs panels: each compared row drawn from its table's proportion difference (or listed as missing)
    gcs = report["gcs_panels"][0]
    drawn = {(p["table"], p["run"]) for p in gcs["panels"]}
    assert drawn | {tuple(m.split("/")) for m in gcs["missing"]} == {("t", "ros"), ("e", "edge")}
    for table in report["tables"]:
        for row in table["rows"]:
            if "baseline" in row:
                assert ((table["name"], row["run"]) in drawn) == ("proportion_difference" in row["gcs"])
    if drawn:
        assert (report_dir / gcs["figure"]).read_bytes()[:4] == b"\x89PNG" and gcs["figure"] in page
    assert "## G_cs panels" in md and ("(b) E" in md) == (("e", "edge") in drawn and len(drawn) == 2)

    # a checkpoint of the run, shipped under another name, is reused instead of training
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    planned = runner.plan(load_study(spec_path), out, None)
    shutil.copy(planned["base"].checkpoint, shipped / "tiny.pt")
    again = runner.plan(load_study(spec_path), tmp_path / "fresh", shipped)
    assert again["base"].shipped is not None and again["base"].shipped.name == "tiny.pt"
    assert again["ros"].shipped is None  # another augmentation: other weights
    with pytest.raises(InputError, match="not a study folder"):
        build_report(load_study(spec_path), tmp_path / "nothing")

    # a study still under way: --partial reports the rows that are tested, and says what is not
    ros_test = runner.test_folder(out, planned["ros"], "tgt")
    shutil.move(str(ros_test), str(tmp_path / "ros_test_aside"))
    with pytest.raises(InputError, match="no test output"):
        build_report(load_study(spec_path), out, shipped=None)
    assert main(["study", "report", str(out), "--out", str(tmp_path / "partial"), "--no-shipped", "--partial"]) == 0
    part = json.loads((tmp_path / "partial" / "report.json").read_text())
    assert {"where": "t", "run": "ros"} in part["left_out"] and {"where": "mount", "run": "ros"} not in part["left_out"]
    t = next(t for t in part["tables"] if t["name"] == "t")
    assert [r["run"] for r in t["rows"]] == ["base"] and "difference" not in t["rows"][0]
    assert sum(part["claims"].values()) == 0  # the only comparison of the study needs the missing row
    assert (tmp_path / "partial" / "report.md").read_text().count("Partial report: 1 table rows") == 1
    assert "id='partial'" in (tmp_path / "partial" / "index.html").read_text()


def test_the_paper_study_resolves_every_run_and_table(monkeypatch):
    """configs/studies/paper.yaml: every run's config resolves (bases, augmentations, overrides),
    the decoding variants share the shipped CornerPoint3D's training, the shipped models are reused."""
    monkeypatch.chdir(ROOT)
    spec = load_study("configs/studies/paper.yaml")
    planned = runner.plan(spec, Path("runs/study_paper"))
    assert len(spec.tables) == 20 and len(planned) == 57
    assert [len(g.panels) for g in spec.gcs_panels] == [9]  # the paper's figure of nine G_cs panels
    for name in ("cornerpoint3d_w_no-vote", "cornerpoint3d_w_heading-from-size", "cornerpoint3d_w_nearest-only"):
        assert planned[name].folder == planned["cornerpoint3d_w"].folder
    for run, name in (("second_w", "second"), ("second_w-edge", "second-edgehead"), ("centerpoint_w", "centerpoint"),
                      ("centerpoint_w-edge", "centerpoint-edgehead"), ("cornerpoint3d_w", "cornerpoint3d"),
                      ("cornerpoint3d_w-edge", "cornerpoint3d-edge")):
        assert planned[run].shipped == Path(f"checkpoints/{name}_sim-waymo.pt"), run
    assert planned["second_n"].weights_hash != planned["second_w"].weights_hash
    for table in spec.tables:
        if table.name != "additions_w2k":
            assert set(table.paper) == set(table.rows), table.name  # the paper's number beside every row


def _synthetic_report(figures: Path) -> dict:
    from cornerpoint3d.metrics.gcs_analysis import proportion_difference
    from cornerpoint3d.viz.gcs_plots import plot_proportion_difference

    import numpy as np

    rng = np.random.default_rng(0)
    plot_proportion_difference(proportion_difference(rng.uniform(0, 2, 300), rng.uniform(0, 1, 300)),
                               figures / "t__b_vs_a.png", "A", "B")
    cell = lambda v: {"value": v, "low": v - 1.5, "high": v + 1.5}  # noqa: E731
    errors = lambda p90: {"pairs": 180, "matched_share": 0.9, "centre_median": 0.15, "heading_median_deg": 2.5,  # noqa
                          "heading_p90_deg": p90, "flipped_share": 0.05, "length_mean": -0.04, "width_mean": 0.1}
    rows = [{"run": "a", "label": "Model A", "run_id": "a-1", "frames": 200, "gcs_median": 0.61,
             "sim": {"bev": cell(41.25)}, "paper": {"bev": 49.2}, "errors": errors(17.25)},
            {"run": "b", "label": "Model B", "run_id": "b-2", "frames": 200, "gcs_median": 0.48,
             "sim": {"bev": cell(44.75)}, "paper": {"bev": 52.3}, "errors": errors(6.5),
             "baseline": "a", "baseline_label": "Model A",
             "difference": {"bev": {**cell(3.5), "within_noise": False}}, "paper_improvement_percent": {"bev": 6.3},
             "sim_improvement_percent": {"bev": 8.5}, "claims": {"bev": HOLDS},
             "gcs": {"median_a": 0.61, "median_b": 0.48, "figure": "figures/t__b_vs_a.png"}}]
    from cornerpoint3d.viz.pr_curves import plot_precision_recall

    curve = [1.0] * 10 + [0.8] * 20 + [0.0] * 11
    plot_precision_recall({"Model A": {"bev": curve}, "Model B": {"bev": curve[::-1]}}, {"bev": "AP_BEV"}, "pr",
                          figures / "t__precision_recall.png")
    table = {"name": "t", "title": "A table", "target": "sim-kitti", "protocol": "kitti", "level": "moderate",
             "alpha": 1.0, "metrics": ["bev"], "rows": rows, "replicates": 500,
             "pr_figure": "figures/t__precision_recall.png"}
    return {"study": "s", "spec": "s.yaml", "description": "d", "tables": [table],
            "claims": {HOLDS: 1, NOISE: 0, OPPOSITE: 0}}


def test_gcs_panels_draw_the_compared_rows_and_list_the_missing(tmp_path):
    import numpy as np

    from cornerpoint3d.metrics.gcs_analysis import proportion_difference
    from cornerpoint3d.study.render import panels_caption
    from cornerpoint3d.study.report import gcs_panels_result
    from cornerpoint3d.study.spec import GcsPanelsSpec

    rng = np.random.default_rng(2)
    pd = proportion_difference(rng.uniform(0, 2, 100), rng.uniform(0, 1, 100)).to_json()
    tables = [{"name": "t", "target": "sim-kitti", "rows": [
        {"run": "a", "label": "A"},
        {"run": "b", "label": "B", "baseline": "a", "baseline_label": "A", "gcs": {"proportion_difference": pd}},
        {"run": "c", "label": "C", "baseline": "a", "baseline_label": "A", "gcs": {"pairs_a": 3, "pairs_b": 0}}]}]
    spec = GcsPanelsSpec("g", "two panels", (("t", "b"), ("t", "c"), ("u", "x")), columns=2, labels={"t/b": "bee"})
    result = gcs_panels_result(spec, tables, tmp_path)
    assert result["panels"] == [{"table": "t", "run": "b", "title": "bee"}]
    assert result["missing"] == ["t/c", "u/x"]  # no matched pairs; a table the (partial) report lacks
    assert (tmp_path / "g.png").read_bytes()[:4] == b"\x89PNG" and result["figure"] == "figures/g.png"
    assert panels_caption(result).endswith("(a) bee. Not drawn (row not tested, or no matched pairs): t/c, u/x.")
    assert "figure" not in gcs_panels_result(GcsPanelsSpec("h", "none", (("t", "c"),)), tables, tmp_path)


def test_the_readme_block_shows_the_error_breakdown_where_a_claim_fails(tmp_path):
    from cornerpoint3d.study.render import readme_section, to_markdown

    report = _synthetic_report(tmp_path)
    assert "Where the boxes differ" not in readme_section(report)  # the comparison holds
    assert "| Model B | 180 | 90 % | 0.150 | 2.5 | 6.5 | 5.0 % | -0.040 | +0.100 |" in to_markdown(report)
    report["tables"][0]["rows"][1]["claims"] = {"bev": OPPOSITE}
    block = readme_section(report)
    assert "Where the boxes differ" in block and "| Model A | 180 | 90 % | 0.150 | 2.5 | 17.2 |" in block


def _two_table_report(tmp_path: Path) -> dict:
    """The synthetic report with a second table ``u`` (another title, the comparison going the other way)."""
    import copy

    report = _synthetic_report(tmp_path)
    other = copy.deepcopy(report["tables"][0])
    other.update(name="u", title="Another table")
    other["rows"][1]["claims"] = {"bev": OPPOSITE}
    report["tables"].append(other)
    report["claims"] = {HOLDS: 1, NOISE: 0, OPPOSITE: 1}
    return report


def test_a_headline_block_is_whole_tables_of_the_full_block(tmp_path):
    from cornerpoint3d.study.render import headline_section, readme_section

    report = _two_table_report(tmp_path)
    full = readme_section(report)
    head = headline_section(report, ["u"])
    assert head.startswith("The paper's comparisons on the simulator: 1 of 2 hold")
    assert "#### Another table" in head and "#### A table" not in head and "Training:" not in head
    tables = head.split("\n\n#### ")
    assert len(tables) == 2 and "\n#### " + tables[1] in full  # the whole table, as the full block has it
    assert "Where the boxes differ" in head  # its comparison goes the other way, as in the full block
    both = headline_section(report, ["u", "t"])
    assert both.index("#### Another table") < both.index("#### A table")  # the order named
    with pytest.raises(InputError, match="no table nope"):
        headline_section(report, ["t", "nope"])


def test_the_blocks_of_a_page_are_rewritten_and_bad_marker_lines_refused(tmp_path):
    from cornerpoint3d.study.render import (_markers, headline_markers, headline_section, readme_section,
                                            render_blocks, update_readme)

    report = _two_table_report(tmp_path)
    (fb, fe), (hb, he) = _markers("s"), headline_markers("s", ["t"])
    other = "<!-- study report other: generated by `cornerpoint3d study report --readme`, do not edit -->"
    text = f"a\n{hb}\nold\n{he}\nb\n{fb}\nold\n{fe}\n{other}\nkept\n"
    new = render_blocks(text, report, tmp_path / "p.md")
    assert new == (f"a\n{hb}\n{headline_section(report, ['t'])}{he}\nb\n{fb}\n{readme_section(report)}{fe}\n"
                   f"{other}\nkept\n")
    assert render_blocks(new, report, tmp_path / "p.md") == new  # rewriting again changes nothing
    two = headline_markers("s", ["u", "t"])
    assert "#### Another table" in render_blocks(f"{two[0]}\n{two[1]}\n", report, tmp_path / "p.md")
    bad = {"no block of the study": f"{other}\n<!-- end of study report other -->\n",
           "no end line": f"{hb}\nold\n",
           "two full blocks": f"{fb}\n{fe}\n{fb}\n{fe}\n",
           "a block inside another": f"{fb}\n{hb}\n{he}\n{fe}\n",
           "a misspelt headline": f"<!-- study headline s: t -->\n{he}\n"}
    for why, page in bad.items():
        with pytest.raises(InputError, match="marker lines"):
            render_blocks(page, report, tmp_path / "p.md")
    with pytest.raises(InputError, match="names no table"):
        render_blocks(hb.replace("tables t;", "tables ;") + f"\n{he}\n", report, tmp_path / "p.md")
    with pytest.raises(InputError, match="no table x"):
        render_blocks(headline_markers("s", ["x"])[0] + f"\n{he}\n", report, tmp_path / "p.md")
    good, broken = tmp_path / "good.md", tmp_path / "broken.md"
    good.write_text(text)
    broken.write_text(f"{hb}\n")
    with pytest.raises(InputError):
        update_readme([good, broken], report)
    assert good.read_text() == text  # checked before any file is written
    update_readme([good], report)
    assert good.read_text() == new


def _block(text: str, begin_prefix: str, end: str) -> tuple:
    """(begin line, body) of the one block opening with ``begin_prefix`` in ``text``."""
    start = text.index(begin_prefix)
    begin, body = text[start:text.index(end, start)].split("\n", 1)
    return begin, body


def test_the_front_page_headline_is_whole_tables_of_the_results_page():
    """README.md's headline block holds, verbatim, the opening and the named tables of the full
    block on docs/results/: what `study report --readme docs/results/STUDY.md --readme README.md`
    writes from one report."""
    import re

    study = "paper"
    begin, head = _block((ROOT / "README.md").read_text(), f"<!-- study headline {study}: tables ",
                         f"<!-- end of study headline {study} -->")
    _, full = _block((ROOT / "docs" / "results" / f"{study}.md").read_text(), f"<!-- study report {study}: ",
                     f"<!-- end of study report {study} -->")
    names = begin.split(": tables ", 1)[1].split(";")[0].split()
    titles = {t.name: t.title for t in load_study(ROOT / "configs" / "studies" / f"{study}.yaml").tables}
    parts = re.split(r"(?m)^(?=#### |The paper's comparisons on the simulator:$)", full)
    opening = "".join(p + "\n\n" for p in parts[0].split("\n\n") if p and not p.startswith("Training: "))
    chunks = {p.split("\n", 1)[0][len("#### "):]: p for p in parts[1:-1]}
    assert len(names) >= 2 and all(titles[n] in chunks for n in names)
    assert head == (opening + "".join(chunks[titles[n]] for n in names)).rstrip() + "\n"


@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs Debian's chromium (apt-get install chromium)")
def test_the_html_report_renders_in_a_headless_browser(tmp_path):
    """The page a user opens: Chromium loads it, every table and number is in the DOM, the picture loads."""
    import subprocess

    from cornerpoint3d.study.render import to_html

    (tmp_path / "figures").mkdir()
    page = tmp_path / "index.html"
    page.write_text(to_html(_synthetic_report(tmp_path / "figures")))
    dom = subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=5000",
                          "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120).stdout
    assert "<table id=\"t\">" in dom
    assert "41.2 [39.8, 42.8] (paper 49.2)" in dom and "+3.5 [+2.0, +5.0] (paper +3.1, +6 %)" in dom
    assert "0.610 -&gt; 0.480" in dom
    assert "1 of 1 hold" in dom
    assert dom.count('data-loaded="true"') == 2 and 'data-loaded="false"' not in dom  # G_cs and PR pictures
    assert "<table id=\"t__errors\">" in dom and "<td>17.2</td>" in dom and "<td>6.5</td>" in dom


def test_a_domain_only_tested_on_gets_only_the_frames_its_tests_read(tmp_path, tiny_config):
    spec = load_study(_spec(tmp_path, tiny_config))
    out = tmp_path / "study"
    assert runner.needed_splits(spec, runner.plan(spec, out, None)) == {"src": ("train", "val"), "tgt": ("val",)}
    for name in ("base", "ros"):  # trained: their source is needed no more
        planned = runner.plan(spec, out, None)
        planned[name].folder.mkdir(parents=True, exist_ok=True)
        planned[name].checkpoint.write_bytes(b"")
    needed = runner.needed_splits(spec, runner.plan(spec, out, None))
    assert needed == {"tgt": ("val",)}
    (generate, *tests) = runner.commands(spec, out, shipped=None)  # `study list` prints the same
    assert shlex.split(generate)[1:3] == ["sim", "generate"] and "--split val" in generate and len(tests) == 2
    assert main(shlex.split(generate)[1:]) == 0
    assert runner.commands(spec, out, shipped=None) == tests
    tgt = spec.domains["tgt"]
    assert len(list((tmp_path / "tgt" / "training" / "label_2").iterdir())) == 12  # the 12 val frames of 24
    assert not runner.domain_missing(tgt, ("val",)) and runner.domain_missing(tgt)
    # a test that reads the train split needs it generated too
    spec = load_study(_spec(tmp_path, tiny_config, f"  on_train: {{config: {tiny_config}, source: src, "
                                                   "test_set: {eval.split: train}}",
                            "  - {name: u, title: train split, target: tgt, rows: [on_train]}"))
    assert runner.needed_splits(spec, runner.plan(spec, out, None))["tgt"] == ("train", "val")


def test_the_sensor_whatif_study_plans_its_sweeps(monkeypatch, tmp_path):
    """configs/studies/sensor_whatif.yaml: the shipped models only (nothing to train), targets that
    differ from the KITTI preset only where the spec says."""
    monkeypatch.chdir(ROOT)
    spec = load_study("configs/studies/sensor_whatif.yaml")
    listed = runner.commands(spec, tmp_path / "study")
    # on a fresh clone the six targets are generated first: `study generate` where the spec changes the preset
    used = runner.used_domains(spec, runner.plan(spec, tmp_path / "study"))
    assert "sim-waymo" not in used  # the models' source: nothing trains on it
    missing = [spec.domains[n] for n in used if runner.domain_missing(spec.domains[n])]
    assert [c.split()[1] for c in listed] == ["study" if d.overrides else "sim" for d in missing] + ["test"] * 12
    assert all(c.split()[2] == "generate" for c in listed[:len(missing)])
    base = runner.domain_config(spec.domains["kitti-64-beams"])
    high = runner.domain_config(spec.domains["kitti-mount-2.5"])
    few = runner.domain_config(spec.domains["kitti-32-beams"])
    assert (high.sensor.mount_height, high.z_shift) == (2.5, 2.37) and high.scene == base.scene
    assert sum(b[0] for b in few.sensor.elevation_blocks) == 32 and few.labels == base.labels


def test_the_checkpoint_manifest_describes_the_shipped_files():
    """checkpoints/MANIFEST.json (written by ``study publish`` or ``study manifest``) lists every shipped
    checkpoint with its current size and SHA-256: replacing a model without regenerating it fails here."""
    from cornerpoint3d.study.manifest import file_sha256

    manifest = json.loads((ROOT / "checkpoints" / "MANIFEST.json").read_text())
    entries = {e["file"]: e for e in manifest["checkpoints"]}
    assert set(entries) == {p.name for p in (ROOT / "checkpoints").glob("*.pt")}
    for name, e in entries.items():
        path = ROOT / "checkpoints" / name
        assert e["bytes"] == path.stat().st_size and e["sha256"] == file_sha256(path), name
        assert e["simulator_version"] == 2 and e["source"] in ("sim-waymo", "sim-nuscenes", "sim-kitti")
        assert (e["first_stage"] is None) == ("edge" not in e["model"]), name
        assert e["within_domain_val"]["frames"] == 200 and e["storage"] in ("float32", "float16", "float16-large")
        assert all(cell["low"] <= cell["value"] <= cell["high"]
                   for m, cell in e["within_domain_val"].items() if m in ("bev", "3d", "cs_bev", "cs_abs")), name
    assert manifest["total_bytes"] == sum(e["bytes"] for e in entries.values()) < 200e6


# ---------------------------------------------------------------- steps side by side (--jobs)


def _write_step(payload) -> int:
    """A job for run_jobs: append its name to a file (first waiting, up to a minute, for the job
    ``after`` names to have written its own, when given); fail on request."""
    import time as _time

    path, name, after, fail = payload
    deadline = _time.monotonic() + 60.0
    while after and _time.monotonic() < deadline and after not in Path(path).read_text().split():
        _time.sleep(0.05)
    with open(path, "a") as f:
        f.write(name + "\n")
    print(f"step {name} output")
    if fail:
        raise InputError(f"step {name} was told to fail")
    return 0


def test_parallel_jobs_wait_for_what_they_need_and_skip_after_a_failure(tmp_path):
    from cornerpoint3d.study.parallel import SKIPPED, Job, run_jobs

    order = tmp_path / "order.txt"

    def job(name, needs=(), after=None, fail=False):
        return Job(name, _write_step, (str(order), name, after, fail), tmp_path / "logs" / f"{name}.log", needs)

    order.write_text("")
    lines = []
    status = run_jobs([job("a", after="b"), job("b"), job("c", needs=("a",)), job("bad", fail=True),
                       job("after_bad", needs=("bad",)), job("d", needs=("b", "elsewhere"))], 2, lines.append)
    assert status == {"a": 0, "b": 0, "c": 0, "bad": 1, "after_bad": SKIPPED, "d": 0}
    done = order.read_text().split()
    assert sorted(done) == ["a", "b", "bad", "c", "d"] and done.index("c") > done.index("a")
    assert done[0] == "b"  # two at a time: b ran while a waited for it (one at a time, a would time out first)
    assert "step c output" in (tmp_path / "logs" / "c.log").read_text()
    assert "told to fail" in (tmp_path / "logs" / "bad.log").read_text()
    assert any("FAILED" in line and "bad" in line for line in lines)
    assert any(line == "study: skip after_bad (a step it needs failed)" for line in lines)
    with pytest.raises(InputError, match="same name"):
        run_jobs([job("a"), job("a")], 2)


@pytest.mark.slow
def test_a_study_run_side_by_side_gives_the_same_models_and_metrics(tmp_path, tiny_config, monkeypatch):
    """--jobs 2: runs train in their own processes (one each), the second stage after its first,
    the tests after their runs; the weights and metrics equal those of the one-by-one study."""
    import torch

    from test_engine_stage_two import _stage_two_config

    edge = _stage_two_config(tmp_path, tiny_config)
    spec_path = _spec(tmp_path, tiny_config,
                      f"  edge: {{config: {edge}, source: src, first_stage: base, release: edge_model.pt}}",
                      "  - {name: e, title: edge, target: tgt, rows: [base, edge], baselines: {edge: base}}")
    common = ["study", "run", str(spec_path), "--no-shipped", "--device", "cpu"]
    assert main(common + ["--out", str(tmp_path / "one"), "--processes", "1", "--threads", "1"]) == 0
    assert main(common + ["--out", str(tmp_path / "two"), "--jobs", "2"]) == 0
    assert not list((tmp_path / "two" / "logs").glob("test-claims-*"))  # the run's claims go with it
    spec = load_study(spec_path)
    one, two = runner.plan(spec, tmp_path / "one", None), runner.plan(spec, tmp_path / "two", None)
    for name in ("base", "ros", "edge"):
        a = torch.load(one[name].checkpoint, weights_only=True)["model"]
        b = torch.load(two[name].checkpoint, weights_only=True)["model"]
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
        log = tmp_path / "two" / "logs" / f"{two[name].run_id}.log"
        assert "iterations done" in log.read_text()
    for name, target in spec.evaluations():
        m1 = json.loads((runner.test_folder(tmp_path / "one", one[name], target) / "metrics.json").read_text())
        m2 = json.loads((runner.test_folder(tmp_path / "two", two[name], target) / "metrics.json").read_text())
        assert m1 == m2, (name, target)
    assert runner.commands(spec, tmp_path / "two", shipped=None) == []

    # publish: the tables' runs into a release folder, float16 only within the tolerance
    from cornerpoint3d.study.publish import publish, tables_matching

    assert tables_matching(spec, ["*"]) == ["t", "e"]
    with pytest.raises(InputError, match="no table"):
        tables_matching(spec, ["main_*"])
    half = publish(spec, tmp_path / "two", tmp_path / "half", ["t", "e"], tolerance=1e9, jobs=2, log=lambda _: None)
    assert [p.run for p in half] == ["base", "ros", "edge"] and {p.storage for p in half} == {"float16"}
    assert all(p.tests[0] == "src" and "tgt" in p.tests for p in half)
    assert all(set(p.changes) == {"float16"} for p in half)  # float16 passed: nothing else tried
    # published as it goes: a run still training is refused, or with finished_only left for later
    import shutil

    shutil.copytree(tmp_path / "two", tmp_path / "part")
    part = runner.plan(spec, tmp_path / "part", None)
    part["edge"].checkpoint.rename(part["edge"].folder / "held.pt")
    with pytest.raises(InputError, match="1 runs have no checkpoint yet: edge"):
        publish(spec, tmp_path / "part", tmp_path / "asgo", ["t", "e"], tolerance=1e9, log=lambda _: None)
    said: list = []
    first = publish(spec, tmp_path / "part", tmp_path / "asgo", ["t", "e"], tolerance=1e9, log=said.append,
                    finished_only=True)
    assert [p.run for p in first] == ["base", "ros"] and any("left for a later call: edge" in s for s in said)
    # the second stage, started before its first stage was published, resumes from the file it recorded
    # (here at its last iteration: only the export is left) rather than stopping at the new path
    started = runner.plan(spec, tmp_path / "part", tmp_path / "asgo")
    assert started["base"].shipped == tmp_path / "asgo" / "base.pt" and started["edge"].shipped is None
    assert runner.train_request(spec, started["edge"], started).init == str(two["base"].checkpoint)
    assert main(["study", "run", str(spec_path), "--out", str(tmp_path / "part"), "--checkpoints",
                 str(tmp_path / "asgo"), "--device", "cpu", "--processes", "1", "--threads", "1"]) == 0
    resumed = torch.load(part["edge"].checkpoint, weights_only=True)["model"]
    held = torch.load(part["edge"].folder / "held.pt", weights_only=True)["model"]
    assert resumed.keys() == held.keys() and all(torch.equal(resumed[k], held[k]) for k in held)
    (part["edge"].folder / "held.pt").rename(part["edge"].checkpoint)
    then = publish(spec, tmp_path / "part", tmp_path / "asgo", ["t", "e"], tolerance=1e9, log=lambda _: None,
                   finished_only=True)
    assert [p.run for p in then] == ["edge"]  # the rest is shipped already
    edge_ckpt = torch.load(tmp_path / "asgo" / "edge_model.pt", weights_only=True)  # its release name
    assert edge_ckpt["config"]["train"]["init_from"] == str(tmp_path / "asgo" / "base.pt")
    for p in half:  # the same weights as a publish in one go
        a, b = (torch.load(f, weights_only=True)["model"] for f in (p.file, tmp_path / "asgo" / p.file.name))
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), p.run
    # the second stage keeps its first stage's tensors as that one is published: the same weights
    base_w, edge_w = (torch.load(p.file, weights_only=True)["model"] for p in (half[0], half[2]))
    assert half[2].first_stage_storage == "float16" and half[0].first_stage_storage is None
    assert all(torch.equal(edge_w[f"first_stage.{k}"], v) for k, v in base_w.items())
    assert torch.load(half[2].file, weights_only=True)["release"]["first_stage_storage"] == "float16"
    # the tiny models have no tensor of a RoI head's size: call the second stage's largest large
    from cornerpoint3d.engine import release_storage

    edge_state = torch.load(two["edge"].checkpoint, weights_only=True)["model"]
    monkeypatch.setattr(release_storage, "LARGE_TENSOR_ELEMENTS",
                        max(v.numel() for v in edge_state.values() if v.is_floating_point()))
    full = publish(spec, tmp_path / "two", tmp_path / "full", ["t", "e"], tolerance=-1, log=lambda _: None)
    assert {p.storage for p in full} == {"float32"}  # every change exceeds a negative tolerance
    for p, q in zip(half, full):  # a float32 first stage: the second stage's candidates keep it so
        assert p.file.stat().st_size < q.file.stat().st_size and q.first_stage_storage in (None, "float32")
        assert p.changes["float16"] == q.changes["float16"] or p.run == "edge"
    assert set(full[2].changes) == {"float16", "float16-large"}  # both tried before float32
    # a first stage published in float32, its second stage then in float16: that keeps the first
    # stage's tensors float32, as published, so a regeneration tests the two in one pass
    mixed = tmp_path / "mixed"
    assert {p.storage for p in publish(spec, tmp_path / "two", mixed, ["t"], tolerance=-1, log=lambda _: None)} \
        == {"float32"}
    work = tmp_path / "two" / "publish"  # a candidate of that name another publish wrote otherwise is not reused
    shutil.copy(work / f"{two['edge'].run_id}.float16.first-float16.pt", work / f"{two['edge'].run_id}.float16.pt")
    (late,) = publish(spec, tmp_path / "two", mixed, ["e"], tolerance=1e9, log=lambda _: None)
    rewritten = torch.load(work / f"{two['edge'].run_id}.float16.pt", weights_only=True)
    assert rewritten["release"]["first_stage_storage"] == "float32"  # tested as what it is
    assert (late.run, late.storage, late.first_stage_storage) == ("edge", "float16", "float32")
    base_w, edge_w = (torch.load(mixed / f, weights_only=True)["model"] for f in ("base.pt", "edge_model.pt"))
    assert all(torch.equal(edge_w[f"first_stage.{k}"], v) for k, v in base_w.items())
    assert {v.dtype for k, v in edge_w.items() if v.is_floating_point() and not k.startswith("first_stage.")} \
        == {torch.float16}
    assert main(["study", "run", str(spec_path), "--out", str(tmp_path / "regen"), "--checkpoints", str(mixed),
                 "--no-train", "--jobs", "2", "--device", "cpu"]) == 0
    passes = [line for f in (tmp_path / "regen" / "logs").glob("tests-*-of-*.log")
              for line in f.read_text().splitlines() if "one pass through their first stage" in line]
    assert any("test base on tgt" in line and "test edge on tgt" in line for line in passes), passes
    large = tmp_path / "two" / "publish" / f"{two['edge'].run_id}.float16-large.pt"
    stored = torch.load(large, weights_only=True)["model"]
    assert {v.dtype for v in stored.values() if v.is_floating_point()} == {torch.float16, torch.float32}
    for folder in ("half", "full"):
        shipped = runner.plan(spec, tmp_path / "fresh", tmp_path / folder)
        files = {"base": "base.pt", "ros": "ros.pt", "edge": "edge_model.pt"}
        assert all(shipped[n].shipped == tmp_path / folder / f for n, f in files.items())
        manifest = json.loads((tmp_path / folder / "MANIFEST.json").read_text())
        entries = {e["run"]: e for e in manifest["checkpoints"]}
        assert set(entries) == {"base", "ros", "edge"} and entries["edge"]["first_stage"] == "base.pt"
        assert {e["storage"] for e in entries.values()} == {"half": {"float16"}, "full": {"float32"}}[folder]
        assert entries["ros"]["within_domain_val"]["frames"] > 0  # its test on its own source, run by publish
        bev = entries["ros"]["within_domain_val"]["bev"]  # with its bootstrap interval, the test had none
        assert bev["low"] <= bev["value"] <= bev["high"]
        # rewritten without the study folder (a fresh checkout), the manifest keeps what it knew of each file
        from cornerpoint3d.study.manifest import write_manifest

        write_manifest(spec, None, tmp_path / folder)
        assert json.loads((tmp_path / folder / "MANIFEST.json").read_text()) == manifest
    # the float32 copy predicts as the run's own checkpoint did (the study's metrics)
    again = tmp_path / "again"
    main(["test", "--ckpt", str(tmp_path / "full" / "edge_model.pt"), "--data", str(tmp_path / "tgt"),
          "--out", str(again)])
    edge_test = runner.test_folder(tmp_path / "two", two["edge"], "tgt")
    assert json.loads((again / "metrics.json").read_text())["results"] == \
        json.loads((edge_test / "metrics.json").read_text())["results"]


def _step_with_a_child(payload) -> int:
    """A job that starts a child process (as a DataLoader does), notes both pids, and waits."""
    import subprocess as _subprocess
    import sys as _sys
    import time as _time

    child = _subprocess.Popen([_sys.executable, "-c", "import time; time.sleep(600)"])
    Path(payload).write_text(f"{os.getpid()} {child.pid}")
    _time.sleep(600)
    return 0


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"  # a zombie has ended
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc")
@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_stopping_a_side_by_side_study_stops_its_jobs_and_their_children(tmp_path, how):
    """SIGTERM or SIGKILL to `study run --jobs N` ends every running job and the processes the
    jobs started (a job's data workers would otherwise outlive it)."""
    import signal
    import subprocess
    import sys
    import time

    pids = tmp_path / "pids.txt"
    code = ("import sys; from pathlib import Path; from cornerpoint3d.study.parallel import Job, run_jobs; "
            "import test_study; "
            f"run_jobs([Job('a', test_study._step_with_a_child, {str(pids)!r}, Path({str(tmp_path / 'a.log')!r}))], 1)")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT / "tests"), str(ROOT / "src")]))
    runner_proc = subprocess.Popen([sys.executable, "-c", code], env=env, cwd=tmp_path)
    deadline = time.monotonic() + 120
    while not (pids.is_file() and len(pids.read_text().split()) == 2):
        assert time.monotonic() < deadline and runner_proc.poll() is None, "the job did not start"
        time.sleep(0.2)
    job, child = (int(p) for p in pids.read_text().split())
    assert _alive(job) and _alive(child)
    runner_proc.send_signal(getattr(signal, how))
    runner_proc.wait(60)
    deadline = time.monotonic() + 30
    while (_alive(job) or _alive(child)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(job) and not _alive(child)


def test_the_training_line_says_which_times_are_missing():
    from cornerpoint3d.study.render import training_line

    report = {"training": {"runs": [{"run": "a", "seconds": 1800.0, "shipped": True},
                                    {"run": "b", "seconds": None, "shipped": True}],
                           "total_seconds": 1800.0, "unrecorded": ["b"]}}
    line = training_line(report)
    assert line.startswith("Training: 2 trained models; the 1 with a recorded time took 0.5 h") and "for b " in line
    report["training"].update(runs=report["training"]["runs"][:1], unrecorded=[])
    assert training_line(report).startswith("Training: 1 trained models, 0.5 h of run time")
    assert training_line({"training": {"runs": [], "total_seconds": 0, "unrecorded": []}}) is None


def test_a_key_added_later_keeps_the_run_id_at_its_earlier_behaviour():
    """``model.roi_head.first_stage_precision: float32`` trains as before the key existed, so a
    run's weights hash (its folder, a shipped checkpoint's match) is the one it had without the
    key; any other value is another training and another id."""
    before = {"model": {"roi_head": {"type": "edgehead"}}, "train": {"seed": 0}}
    same = {"model": {"roi_head": {"type": "edgehead", "first_stage_precision": "float32"}}, "train": {"seed": 0}}
    other = {"model": {"roi_head": {"type": "edgehead", "first_stage_precision": "auto"}}, "train": {"seed": 0}}
    source = {"domain": "sim-waymo", "simulator_version": 2}
    assert runner._hash(same, source, "abc") == runner._hash(before, source, "abc")
    assert runner._hash(other, source, "abc") != runner._hash(before, source, "abc")
    runner._hash({"model": {"roi_head": None}}, source, None)  # a one-stage config: nothing to look into
    plain = {"train": {"seed": 0, "optimizer": {"lr": 0.003}}}
    loop = {"train": {"seed": 0, "optimizer": {"lr": 0.003, "fused": False}}}
    fused = {"train": {"seed": 0, "optimizer": {"lr": 0.003, "fused": True}}}
    assert runner._hash(loop, source, None) == runner._hash(plain, source, None)
    assert runner._hash(fused, source, None) != runner._hash(plain, source, None)
