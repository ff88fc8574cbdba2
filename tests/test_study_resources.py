"""A study spec's SLURM ``resources`` (top-level per kind of job, a run's over them, the
``--slurm-*`` flags over both): read and checked, one line naming the spec's key on bad input,
no change to any run's identity, and each job's sbatch script asking for its own."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Dict

import pytest
import yaml

from cornerpoint3d.commands.main import main
from cornerpoint3d.errors import InputError
from cornerpoint3d.study import runner
from cornerpoint3d.study.slurm import MISSING_PACKAGE, SlurmFlags, SlurmOptions, step_options
from cornerpoint3d.study.spec import load_study

from test_study_cluster import fake_slurm, sbatch_flags, two_stage_spec  # noqa: F401 - fixtures

_TOP = {"train": {"gpus": 1, "cpus": 8, "mem_gb": 32, "time_min": 240, "partition": "gpu"},
        "test": {"cpus": 2, "time_min": 30}}


def _with(spec_path: Path, top: Any = None, **runs: Any) -> Path:
    """The spec at ``spec_path`` with a top-level ``resources`` and runs' ones (run -> mapping)."""
    data = yaml.safe_load(spec_path.read_text())
    if top is not None:
        data["resources"] = top
    for run, value in runs.items():
        data["runs"][run]["resources"] = value
    path = spec_path.with_name("with_resources.yaml")
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_resources_are_read_per_kind_and_run_and_the_flags_win(two_stage_spec):
    path = _with(two_stage_spec, _TOP, ros={"train": {"time_min": 60, "gpus": 2}})
    spec = load_study(path)
    assert spec.resources == _TOP and spec.runs["ros"].resources == {"train": {"time_min": 60, "gpus": 2}}
    assert step_options(spec, "train", "base", SlurmFlags()) == SlurmOptions("gpu", 240, 8, 1, 32)
    assert step_options(spec, "train", "ros", SlurmFlags()) == SlurmOptions("gpu", 60, 8, 2, 32)
    assert step_options(spec, "test", "ros", SlurmFlags()) == SlurmOptions(None, 30, 2, 0, None)
    assert step_options(spec, "train", "ros", SlurmFlags(cpus=6, minutes=90)) == SlurmOptions("gpu", 90, 6, 2, 32)
    plain = load_study(two_stage_spec)
    assert step_options(plain, "train", "base", SlurmFlags()) == SlurmOptions()  # none given: the defaults
    # the resources are no part of a run's identity: the same folders, the same plan
    same = {n: (r.run_id, r.folder) for n, r in runner.plan(spec, Path("o"), None).items()}
    assert same == {n: (r.run_id, r.folder) for n, r in runner.plan(plain, Path("o"), None).items()}


@pytest.mark.parametrize("top, runs, key, message", [
    ({"trian": {}}, {}, "resources.trian", "unknown key (known: train, test)"),
    ({"train": {"gpu": 1}}, {}, "resources.train.gpu", "unknown key (known: partition, time_min, cpus, gpus, mem_gb)"),
    ({"train": {"gpus": -1}}, {}, "resources.train.gpus", "must be at least 0, got -1"),
    ({"test": {"cpus": 0}}, {}, "resources.test.cpus", "must be at least 1, got 0"),
    ({"train": {"mem_gb": "32G"}}, {}, "resources.train.mem_gb", "must be int, got str"),
    ({"train": {"time_min": True}}, {}, "resources.train.time_min", "must be int, got bool"),
    ({"train": {"partition": " "}}, {}, "resources.train.partition", "must not be empty"),
    ([1], {}, "resources", "must be dict, got list"),
    ({"train": 4}, {}, "resources.train", "must be dict, got int"),
    (None, {"ros": {"train": {"time_min": 0}}}, "runs.ros.resources.train.time_min", "must be at least 1, got 0"),
    (None, {"base": {"gpus": 1}}, "runs.base.resources.gpus", "unknown key (known: train, test)"),
])
def test_bad_resources_are_one_line_naming_the_spec_and_key(two_stage_spec, top, runs, key, message):
    path = _with(two_stage_spec, top, **runs)
    with pytest.raises(InputError) as e:
        load_study(path)
    assert str(e.value) == f"{path}: {key}: {message}"


@pytest.mark.parametrize("runs, message", [
    ({}, MISSING_PACKAGE),  # every training has the spec's GPU: on to submitit, missing here
    ({"edge": {"train": {"gpus": 0}}}, "--device cuda with --executor slurm needs --slurm-gpus N or the spec's "
                                       "resources.train.gpus (the GPUs of each training job; run edge has none)"),
])
def test_device_cuda_is_checked_against_the_gpus_the_spec_gives(tmp_path, two_stage_spec, monkeypatch, capsys,
                                                                 runs, message):
    monkeypatch.setitem(sys.modules, "submitit", None)  # import submitit raises ImportError
    path, out = _with(two_stage_spec, {"train": {"gpus": 1}}, **runs), tmp_path / "study"
    assert main(["study", "run", str(path), "--out", str(out), "--no-shipped", "--executor", "slurm",
                 "--device", "cuda"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and not (out / "study.json").exists()


def test_each_job_asks_for_its_spec_resources_with_the_flags_over_them(tmp_path, two_stage_spec, fake_slurm):
    pytest.importorskip("submitit")
    path = _with(two_stage_spec, _TOP, ros={"train": {"time_min": 60}, "test": {"mem_gb": 8}})
    out = tmp_path / "study"
    assert main(["study", "run", str(path), "--out", str(out), "--no-shipped", "--executor", "slurm",
                 "--device", "cuda", "--slurm-cpus", "6"]) == 0
    ids: Dict[str, str] = json.loads((out / "slurm" / "submitted.json").read_text())["jobs"]
    asked = {}
    for name, job_id in ids.items():
        f = sbatch_flags((fake_slurm / f"{job_id}.sh").read_text())
        asked[name] = (f.get("partition"), f["time"], f["cpus-per-task"], f.get("gpus-per-node"), f.get("mem"))
    assert asked == {"train base": ("gpu", "240", "6", "1", "32GB"), "test base on tgt": (None, "30", "6", None, None),
                     "train ros": ("gpu", "60", "6", "1", "32GB"), "test ros on tgt": (None, "30", "6", None, "8GB"),
                     "train edge": ("gpu", "240", "6", "1", "32GB"),
                     "test edge on tgt": (None, "30", "6", None, None)}
