"""Studies on real datasets: a domain's kind (``domain``), ``${NAME}`` roots, ``--root NAME=PATH``,
the commands and requests given the kind, the report's real/simulated labels, and one small
study trained and tested end to end on the three real KITTI frames the project ships."""

from __future__ import annotations

import json
import shlex
import shutil
from pathlib import Path

import pytest
import torch

from cornerpoint3d.commands.main import main
from cornerpoint3d.errors import InputError
from cornerpoint3d.study import runner
from cornerpoint3d.study.domain_roots import parse_roots
from cornerpoint3d.study.spec import load_study

ROOT = Path(__file__).resolve().parents[1]
KITTI = ROOT / "tests" / "data" / "real" / "kitti_object_vis" / "data" / "object" / "training"
CENTERPOINT = ROOT / "configs" / "cpu" / "centerpoint_sim-waymo.yaml"
EDGEHEAD = ROOT / "configs" / "cpu" / "centerpoint-edgehead_sim-waymo.yaml"
#: what makes the CPU recipes fit three frames and a 2-core test: 2 iterations, every frame a split
TINY = ("{train.iterations: 2, data.split: all, eval.split: all, train.num_workers: 0, eval.num_workers: 0}")


def _spec(tmp_path: Path, domain: str, runs: str = "", name: str = "real.yaml") -> Path:
    """A spec with the domain ``real`` (body ``domain``) as source and target of one run."""
    runs = runs or f"  base: {{config: {CENTERPOINT}, source: real, set: {TINY}}}\n"
    path = tmp_path / name
    path.write_text(f"""name: real
domains:
  real: {domain}
runs:
{runs}tables:
  - {{name: k, title: "K->K", target: real, rows: [base]}}
""")
    return path


# ---------------------------------------------------------------- the spec's keys
def test_a_real_domain_names_its_kind(tmp_path):
    spec = load_study(_spec(tmp_path, f"{{root: {tmp_path / 'kitti'}, domain: kitti}}"))
    assert spec.domains["real"].domain == "kitti" and not runner.simulated(spec.domains["real"])


def test_a_root_the_simulator_wrote_is_simulated_without_a_preset(tmp_path):
    (tmp_path / "sim").mkdir()
    (tmp_path / "sim" / "domain.json").write_text(json.dumps({"generator": "cornerpoint3d.sim"}))
    spec = load_study(_spec(tmp_path, f"{{root: {tmp_path / 'sim'}}}"))
    assert runner.simulated(spec.domains["real"])
    (tmp_path / "sim" / "domain.json").write_text(json.dumps({"name": "my-lidar"}))  # a user's own data
    assert not runner.simulated(spec.domains["real"])


def test_a_kind_beside_a_preset_is_refused(tmp_path):
    path = _spec(tmp_path, f"{{root: {tmp_path / 'sim'}, preset: kitti, domain: kitti}}")
    with pytest.raises(InputError, match=r"real\.yaml.*domains\.real\.domain: .*one of preset and domain"):
        load_study(path)


def test_an_unknown_kind_is_refused(tmp_path):
    with pytest.raises(InputError, match=r"domains\.real\.domain: unknown kind 'argo'"):
        load_study(_spec(tmp_path, f"{{root: {tmp_path}, domain: argo}}"))


def test_a_root_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("CP3D_TEST_KITTI", str(tmp_path / "kitti"))
    spec = load_study(_spec(tmp_path, "{root: '${CP3D_TEST_KITTI}/object', domain: kitti}"))
    assert spec.domains["real"].root == f"{tmp_path / 'kitti'}/object"


def test_an_unset_variable_names_the_file_key_and_variable(tmp_path, monkeypatch):
    monkeypatch.delenv("CP3D_TEST_UNSET", raising=False)
    with pytest.raises(InputError, match=r"real\.yaml.*domains\.real\.root: .*CP3D_TEST_UNSET is not set"):
        load_study(_spec(tmp_path, "{root: '${CP3D_TEST_UNSET}', domain: kitti}"))


def test_root_option_replaces_the_root_and_needs_no_variable(tmp_path, monkeypatch):
    monkeypatch.delenv("CP3D_TEST_UNSET", raising=False)
    path = _spec(tmp_path, "{root: '${CP3D_TEST_UNSET}', domain: kitti}")
    spec = load_study(path, parse_roots([f"real={tmp_path / 'elsewhere'}"]))
    assert spec.domains["real"].root == str(tmp_path / "elsewhere")
    with pytest.raises(InputError, match=r"--root nope=\.\.\.: names no domain of the study \(domains: real\)"):
        load_study(path, parse_roots([f"nope={tmp_path}"]))
    with pytest.raises(InputError, match="DOMAIN=PATH"):
        parse_roots(["real"])


def test_list_passes_the_kind_and_the_root_option(tmp_path, capsys):
    path = _spec(tmp_path, "{root: data/nowhere, domain: kitti}")
    out = tmp_path / "study"
    assert main(["study", "list", str(path), "--out", str(out), "--no-shipped", "--root",
                 f"real={tmp_path / 'kitti'}"]) == 0
    steps = [shlex.split(line) for line in capsys.readouterr().out.splitlines()]
    assert [s[1] for s in steps] == ["train", "test", "study"]
    for step in steps[:2]:
        assert step[step.index("--data") + 1] == str(tmp_path / "kitti")
        assert step[step.index("--domain") + 1] == "kitti"
    assert steps[2][2:] == ["report", str(out), "--out", str(out / "report"), "--spec", str(path), "--no-shipped",
                            "--root", f"real={tmp_path / 'kitti'}"]


@pytest.mark.parametrize("action", ["generate", "manifest", "publish"])
def test_every_action_that_reads_the_spec_takes_root_as_list_does(tmp_path, monkeypatch, capsys, action):
    """``--root`` on generate, manifest and publish: the variable need not be set, the root is the
    one given, a name that is no domain of the spec is the same one line as on list and run."""
    monkeypatch.delenv("CP3D_TEST_UNSET", raising=False)
    path = _spec(tmp_path, "{root: '${CP3D_TEST_UNSET}', domain: kitti}")
    data = tmp_path / "kitti"
    data.mkdir()
    ckpts = tmp_path / "ckpts"
    ckpts.mkdir()
    argv = {"generate": ["study", "generate", str(path), "--domain", "real"],
            "manifest": ["study", "manifest", str(path), "--checkpoints", str(ckpts)],
            "publish": ["study", "publish", str(path), "--study", str(tmp_path / "study"), "--tables", "k",
                        "--checkpoints", str(ckpts)]}[action]
    assert main(argv) == 1
    assert "CP3D_TEST_UNSET is not set" in capsys.readouterr().err
    assert main(argv + ["--root", f"nope={data}"]) == 1
    assert "--root nope=...: names no domain of the study (domains: real)" in capsys.readouterr().err
    assert main(argv + ["--root", "real"]) == 1
    assert "--root real: give DOMAIN=PATH" in capsys.readouterr().err
    code = main(argv + ["--root", f"real={data}"])
    said = capsys.readouterr()
    if action == "generate":  # a real domain is checked where --root says it is
        assert code == 0 and f"study: domain real ({data})" in said.out
        assert main(argv + ["--root", f"real={tmp_path / 'none'}"]) == 1
        assert f"domain real: no dataset at {tmp_path / 'none'}" in capsys.readouterr().err
    elif action == "manifest":
        assert code == 0 and json.loads((ckpts / "MANIFEST.json").read_text())["checkpoints"] == []
    else:  # the spec is read; its one run is not trained
        assert code == 1 and "1 runs have no checkpoint yet: base" in said.err


def test_a_listed_study_generate_carries_the_roots_and_generates_there(tmp_path, monkeypatch, capsys):
    """A simulated domain the spec changes is listed as ``study generate``, which reads the spec
    again: with the ``--root``s of the list it needs no variable and writes where they say."""
    monkeypatch.delenv("CP3D_TEST_UNSET", raising=False)
    path = _spec(tmp_path, "{root: '${CP3D_TEST_UNSET}', preset: kitti, frames: 2, seed: 1, val_fraction: 0.5, "
                           "set: {sensor.mount_height: 2.0}}")
    where = tmp_path / "generated"
    assert main(["study", "list", str(path), "--out", str(tmp_path / "study"), "--no-shipped",
                 "--root", f"real={where}"]) == 0
    first = shlex.split(capsys.readouterr().out.splitlines()[0])
    assert first == ["cornerpoint3d", "study", "generate", str(path), "--domain", "real", "--root", f"real={where}"]
    assert main(first[1:]) == 0
    assert sum(json.loads((where / "domain.json").read_text())["splits"].values()) == 2


def test_a_real_source_kind_is_part_of_the_run_id(tmp_path):
    """The kind sets the integration (height, field of view, point features): other weights."""
    with_kind = runner.plan(load_study(_spec(tmp_path, f"{{root: {tmp_path}, domain: kitti}}")), tmp_path, None)
    without = runner.plan(load_study(_spec(tmp_path, f"{{root: {tmp_path}}}")), tmp_path, None)
    assert with_kind["base"].run_id != without["base"].run_id


def test_the_paper_real_study_plans_every_step(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    for name in ("KITTI_ROOT", "NUSCENES_ROOT", "WAYMO_ROOT", "NUSCENES_KITTI_ROOT"):
        monkeypatch.delenv(name, raising=False)
    spec_path = "configs/studies/paper_real.yaml"
    with pytest.raises(InputError, match="WAYMO_ROOT is not set"):
        load_study(spec_path)
    roots = ["kitti=/d/kitti", "nuscenes=/d/nuscenes", "waymo=/d/waymo", "nuscenes-kitti=/d/nuscenes_kitti"]
    assert main(["study", "list", spec_path, "--out", "runs/study_paper_real", "--no-shipped"]
                + [a for r in roots for a in ("--root", r)]) == 0
    steps = [shlex.split(line) for line in capsys.readouterr().out.splitlines()]
    kinds = [s[1] for s in steps]
    trains = [s for s in steps if s[1] == "train"]
    assert kinds == ["train"] * len(trains) + ["test"] * (len(steps) - len(trains) - 1) + ["study"]
    assert all(s[2].startswith("configs/paper/") for s in trains)
    outs = [s[s.index("--out") + 1] for s in trains]
    for s in trains:  # a second stage after the first stage it starts from
        if "--init" in s:
            assert s[s.index("--init") + 1].rsplit("/", 1)[0] in outs[:outs.index(s[s.index("--out") + 1])]
    kinds_of = {"/d/kitti": "kitti", "/d/nuscenes": "nuscenes", "/d/waymo": "waymo", "/d/nuscenes_kitti": "nuscenes"}
    for s in steps[:-1]:
        assert s[s.index("--domain") + 1] == kinds_of[s[s.index("--data") + 1]]
    assert sum("--init" in s for s in trains) >= 10 and len(steps) - len(trains) - 1 >= 50


# ---------------------------------------------------------------- the report's labels
def test_the_report_labels_a_real_target_real():
    from cornerpoint3d.study.render import claim_lines, compared_on, readme_section

    row = {"run": "a", "label": "a", "paper": {"bev": 1.0}, "sim": {"bev": {"value": 10.0, "low": 9.0, "high": 11.0}},
           "gcs_median": None, "frames": 3}
    compared = {"run": "b", "label": "b", "baseline": "a", "baseline_label": "a", "paper": {"bev": 2.0},
                "sim": {"bev": {"value": 12.0, "low": 11.0, "high": 13.0}}, "gcs_median": None, "frames": 3,
                "difference": {"bev": {"value": 2.0, "low": 1.0, "high": 3.0, "within_noise": False}},
                "paper_improvement_percent": {"bev": 100.0}, "claims": {"bev": "holds"}}
    table = {"name": "k", "title": "K", "target": "kitti_real", "protocol": "KITTI", "level": "moderate",
             "alpha": 1.0, "metrics": ["bev"], "rows": [row, compared], "replicates": 10}
    report = {"study": "s", "description": "", "claims": {"holds": 1, "within noise": 0, "opposite": 0},
              "tables": [table]}
    simulated = readme_section(report)
    assert "sim: AP" in simulated and "on the simulator" in simulated
    assert "real data," not in simulated and "real:" not in simulated and "real +" not in simulated
    table["target_data"] = "real"
    text = readme_section(report)
    assert "Target kitti_real (real data, KITTI protocol" in text and "; real: AP [" in text
    assert "sim:" not in text and "sim +" not in text and "simulator" not in text
    assert compared_on(report) == "on the real data"
    assert claim_lines(report)[0].endswith("paper +1.0, real +2.0 [+1.0, +3.0] -> holds")
    report["tables"] = [table, dict(table, target_data="simulated")]
    assert compared_on(report) == "on the simulator and the real data"


# ---------------------------------------------------------------- end to end on real KITTI frames
def test_a_small_study_trains_and_tests_on_real_kitti_frames(tmp_path, capsys):
    data = tmp_path / "kitti"
    for sub in ("velodyne", "calib", "label_2"):
        shutil.copytree(KITTI / sub, data / "training" / sub)
    runs = (f"  base: {{config: {CENTERPOINT}, source: real, set: {TINY}}}\n"
            f"  edge: {{config: {EDGEHEAD}, source: real, first_stage: base, set: {TINY}}}\n")
    path = _spec(tmp_path, "{root: '${CP3D_TEST_REAL_KITTI}', domain: kitti}", runs)
    path.write_text(path.read_text().replace("rows: [base]}", "rows: [base, edge], baselines: {edge: base}}")
                    + "heatmaps:\n  - {name: heat, title: heatmaps on real scans, target: real, runs: [base], frames: 1}\n")
    out = tmp_path / "study"
    root = ["--root", f"real={data}"]
    assert main(["study", "list", str(path), "--out", str(out), "--no-shipped"] + root) == 0
    listed = [shlex.split(line) for line in capsys.readouterr().out.splitlines()]
    assert [s[1] for s in listed] == ["train", "train", "test", "test", "study"]
    assert all(s[s.index("--domain") + 1] == "kitti" for s in listed[:4])
    assert main(["study", "run", str(path), "--out", str(out), "--no-shipped", "--device", "cpu",
                 "--processes", "1", "--threads", "1"] + root) == 0
    for run in ("base", "edge"):
        (folder,) = (out / "runs").glob(f"{run}-*")
        stored = torch.load(folder / "model.pt", map_location="cpu", weights_only=True)
        assert stored["training_data"]["domain"] == "kitti"
    assert main(["study", "report", str(out), "--out", str(out / "report"), "--no-shipped"] + root) == 0
    report = json.loads((out / "report" / "report.json").read_text())
    assert report["tables"][0]["target_data"] == "real"
    text = (out / "report" / "report.md").read_text()
    assert "Target real (real data, kitti protocol" in text and "; real: AP [" in text
    assert "sim: AP" not in text
    (heat,) = report["heatmaps"]  # drawn on the real frames: the kind comes from the spec, not a domain.json
    assert heat["target_data"] == "real" and (out / "report" / heat["runs"][0]["pictures"][0]).is_file()
    assert "Target real (real data), frames" in text
