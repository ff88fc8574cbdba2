"""A study's job graph and ``study run --executor slurm``: the jobs and dependencies submitted,
the sbatch parameters, the flags' checks and the line without submitit; with submitit installed,
a tiny study carried out through submitit's local executor and submitted to a stand-in sbatch."""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path
from typing import Any, Dict, List

import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.errors import InputError
from cornerpoint3d.study import runner
from cornerpoint3d.study.runner import missing_steps, study_jobs
from cornerpoint3d.study.parallel import Job
from cornerpoint3d.study.slurm import MISSING_PACKAGE, SlurmFlags, SlurmOptions, job_parameters, submit_jobs
from cornerpoint3d.study.spec import load_study

from test_engine_cli import _tiny_config
from test_engine_stage_two import _stage_two_config
from test_study import _spec


@pytest.fixture
def two_stage_spec(tmp_path) -> Path:
    """The tiny study of test_study (runs base, ros on src; table t on tgt) with a second stage
    ``edge`` on ``base`` and its table ``e``."""
    config = _tiny_config(tmp_path, tmp_path / "src")
    edge = _stage_two_config(tmp_path, config)
    return _spec(tmp_path, config, f"  edge: {{config: {edge}, source: src, first_stage: base}}",
                 "  - {name: e, title: edge, target: tgt, rows: [base, edge], baselines: {edge: base}}")


def _graph(spec, out: Path, share=None, **options) -> List[Job]:
    planned = runner.plan(spec, out, None)
    to_train, to_test = missing_steps(spec, planned, out)
    return study_jobs(spec, planned, to_train, to_test, out / "logs", share, **options)


# ---------------------------------------------------------------- the job graph (no submitit needed)
def test_a_second_stage_waits_for_its_first_and_a_test_for_its_trainings(tmp_path, two_stage_spec):
    spec = load_study(two_stage_spec)
    out = tmp_path / "study"
    jobs = _graph(spec, out, device="cpu")
    assert [(j.name, j.needs) for j in jobs] == [
        ("train base", ()), ("test base on tgt", ("train base",)),
        ("train ros", ()), ("test ros on tgt", ("train ros",)),
        ("train edge", ("train base",)), ("test edge on tgt", ("train edge", "train base"))]
    planned = runner.plan(spec, out, None)
    train_edge = jobs[4].payload
    assert train_edge.out == str(planned["edge"].folder) and train_edge.init == str(planned["base"].checkpoint)
    assert train_edge.device == "cpu" and train_edge.processes == "auto" and jobs[4].threads is None
    assert jobs[5].payload.ckpt == str(planned["edge"].checkpoint) and jobs[5].threads is None
    # on a shared machine (--jobs N) the same graph, each job with its share of the cores
    shared = _graph(spec, out, share=1, device="cpu")
    assert [(j.name, j.needs) for j in shared] == [(j.name, j.needs) for j in jobs]
    assert shared[4].payload.processes == "1" and shared[4].threads == 1 and shared[5].threads == 1
    # a finished first stage: no longer a job, and no longer waited for
    planned["base"].folder.mkdir(parents=True)
    planned["base"].checkpoint.write_bytes(b"")
    assert [(j.name, j.needs) for j in _graph(spec, out)] == [
        ("test base on tgt", ()), ("train ros", ()), ("test ros on tgt", ("train ros",)),
        ("train edge", ()), ("test edge on tgt", ("train edge",))]
    # a finished test: not a job either
    folder = runner.test_folder(out, planned["ros"], "tgt")
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text("{}")
    assert "test ros on tgt" not in [j.name for j in _graph(spec, out)]


class _FakeJob:
    def __init__(self, job_id: str, fails: bool) -> None:
        self.job_id, self.fails = job_id, fails

    def result(self) -> int:
        if self.fails:
            raise RuntimeError("the job failed")
        return 0


class _FakeExecutor:
    """Records what a submitit executor is given; the jobs whose target is ``_fail`` fail."""

    def __init__(self) -> None:
        self.parameters: Dict[str, Any] = {}
        self.submitted: List[Dict[str, Any]] = []

    def update_parameters(self, **kwargs: Any) -> None:
        self.parameters.update(kwargs)

    def submit(self, fn, target, payload, threads) -> _FakeJob:
        self.submitted.append(dict(self.parameters, payload=payload))
        return _FakeJob(str(100 + len(self.submitted)), target is _fail)


def _ok(payload) -> int:
    return 0


def _fail(payload) -> int:
    return 1


def _jobs(*specs) -> List[Job]:
    return [Job(name, target, name, Path("x.log"), needs) for name, target, needs in specs]


def test_slurm_jobs_carry_their_resources_and_the_ids_of_the_jobs_they_need():
    options = SlurmOptions(partition="gpu", minutes=90, cpus=8, gpus=2, mem_gb=32)
    executor = _FakeExecutor()
    jobs = _jobs(("train a", _ok, ()), ("test a", _ok, ("train a",)), ("train b", _ok, ("train a",)),
                 ("test b", _ok, ("train b", "train a")), ("test c", _ok, ("train gone",)))
    said: List[str] = []
    got = submit_jobs(jobs, executor, lambda job, after: job_parameters(options, f"s {job.name}", after), said.append)
    assert {n: j.job_id for n, j in got.items()} == {"train a": "101", "test a": "102", "train b": "103",
                                                      "test b": "104", "test c": "105"}
    deps = [(s["job_name"], s["dependency"], s["additional_parameters"]) for s in executor.submitted]
    kill = {"kill-on-invalid-dep": "yes"}
    assert deps == [("s train a", None, {}), ("s test a", "afterok:101", kill), ("s train b", "afterok:101", kill),
                    ("s test b", "afterok:103:101", kill), ("s test c", None, {})]  # a need that is no job: met
    assert all((s["partition"], s["time"], s["cpus_per_task"], s["gpus_per_node"], s["mem"])
               == ("gpu", 90, 8, 2, "32GB") for s in executor.submitted)
    assert said[1] == "study: submitted test a (job 102)"
    plain = job_parameters(SlurmOptions(), "x", [])
    assert (plain["partition"], plain["time"], plain["cpus_per_task"], plain["gpus_per_node"], plain["mem"]) \
        == (None, 1440, 4, None, None)  # unset: the cluster's defaults, no GPU asked for
    with pytest.raises(InputError, match="study job test a is listed before the jobs it needs: train a"):
        submit_jobs(list(reversed(jobs[:2])), _FakeExecutor(), lambda job, after: {}, said.append)


def test_an_executor_without_dependencies_gets_a_job_once_its_needs_succeeded():
    executor = _FakeExecutor()
    jobs = _jobs(("train a", _fail, ()), ("test a", _ok, ("train a",)), ("train b", _ok, ()),
                 ("test b", _ok, ("train b",)), ("train c", _ok, ("train a",)), ("test c", _ok, ("train c",)))
    said: List[str] = []
    got = submit_jobs(jobs, executor, None, said.append)
    assert list(got) == ["train a", "train b", "test b"]
    assert [s["payload"] for s in executor.submitted] == ["train a", "train b", "test b"]
    assert "study: skip test c (a step it needs failed)" in said and executor.parameters == {}


def test_submission_refused_names_the_job_and_what_was_queued():
    class Refusing(_FakeExecutor):
        def submit(self, fn, target, payload, threads):
            if payload == "test a":
                raise RuntimeError("sbatch: error: Batch job submission failed\nsbatch: error: invalid partition")
            return super().submit(fn, target, payload, threads)

    with pytest.raises(InputError, match=r"could not submit test a: sbatch: error: invalid partition "
                                         r"\(submitted before it: train a \(101\)\)"):
        submit_jobs(_jobs(("train a", _ok, ()), ("test a", _ok, ("train a",))), Refusing(), lambda j, a: {},
                    lambda _: None)


# ---------------------------------------------------------------- the command line
@pytest.mark.parametrize("flags, message", [
    (["--slurm-cpus", "4"], "--slurm-cpus: the resources of SLURM jobs, for --executor slurm"),
    (["--executor", "local", "--slurm-time", "60", "--slurm-partition", "gpu"],
     "--slurm-partition, --slurm-time: the resources of SLURM jobs, for --executor slurm"),
    (["--executor", "slurm", "--jobs", "2"], "--jobs is for --executor local: on SLURM every step is a job"),
    (["--executor", "slurm", "--device", "cuda"], "--device cuda with --executor slurm needs --slurm-gpus N"),
    (["--executor", "slurm", "--device", "cuda", "--slurm-gpus", "1"], MISSING_PACKAGE),
    (["--executor", "slurm"], MISSING_PACKAGE),
])
def test_slurm_flags_are_checked_and_without_submitit_one_line_names_the_package(
        tmp_path, two_stage_spec, monkeypatch, capsys, flags, message):
    monkeypatch.setitem(sys.modules, "submitit", None)  # import submitit raises ImportError
    out = tmp_path / "study"
    assert main(["study", "run", str(two_stage_spec), "--out", str(out), "--no-shipped"] + flags) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert "pip install 'cornerpoint3d[cluster]'" in MISSING_PACKAGE
    assert not (out / "study.json").exists() and not (tmp_path / "src").exists()  # nothing done


# ---------------------------------------------------------------- through submitit (where it is installed)
def test_a_tiny_study_carried_out_by_submitit_jobs_matches_the_one_by_one_study(tmp_path, two_stage_spec):
    """Each job through submitit's LocalExecutor (a process of its own, the pickled call run by
    ``python -m submitit.core._submit`` as on a node), each after the jobs it needs: the same
    weights and metrics as ``study run --processes 1 --threads 1`` here, and nothing left to do."""
    submitit = pytest.importorskip("submitit")
    import torch

    spec = load_study(two_stage_spec)
    assert main(["study", "run", str(two_stage_spec), "--no-shipped", "--device", "cpu", "--processes", "1",
                 "--threads", "1", "--out", str(tmp_path / "one")]) == 0
    out = tmp_path / "jobs"
    jobs = _graph(spec, out, device="cpu", processes="1", threads=1)
    got = submit_jobs(jobs, submitit.LocalExecutor(folder=str(out / "slurm" / "%j")), None, lambda _: None)
    assert list(got) == [j.name for j in jobs] and all(j.result() == 0 for j in got.values())
    assert runner.commands(spec, out, shipped=None) == []
    one, two = runner.plan(spec, tmp_path / "one", None), runner.plan(spec, out, None)
    for name in ("base", "ros", "edge"):
        a = torch.load(one[name].checkpoint, weights_only=True)["model"]
        b = torch.load(two[name].checkpoint, weights_only=True)["model"]
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    for name, target in spec.evaluations():
        m1 = json.loads((runner.test_folder(tmp_path / "one", one[name], target) / "metrics.json").read_text())
        m2 = json.loads((runner.test_folder(out, two[name], target) / "metrics.json").read_text())
        assert m1 == m2, (name, target)
    assert any((out / "slurm").glob("*/*_log.out"))  # submitit's output under the study folder
    said: List[str] = []  # done: submitting again submits nothing
    runner.run_study(spec, out, None, log=said.append, slurm=SlurmFlags(), device="cpu")
    assert said[-1] == "study: nothing to submit: every step is done"


_SBATCH = """#!/bin/sh
# stands in for SLURM's sbatch: keeps the script, answers as sbatch does
if grep -q -- '--partition=nope' "$1"; then echo "sbatch: error: invalid partition specified: nope" >&2; exit 1; fi
n=$(( $(cat "$FAKE_SLURM/next" 2>/dev/null || echo 500) + 1 ))
echo "$n" > "$FAKE_SLURM/next"
cp "$1" "$FAKE_SLURM/$n.sh"
echo "Submitted batch job $n"
"""
_SACCT = """#!/bin/sh
# stands in for SLURM's sacct -o JobID,State,NodeList --parsable2 -j ID ...: the states the
# test wrote in $FAKE_SLURM/states ("ID|STATE" lines), each job with its batch step as sacct lists it
echo "$@" >> "$FAKE_SLURM/sacct_calls"
echo "JobID|State|NodeList"
while [ $# -gt 0 ]; do
  if [ "$1" = "-j" ]; then
    grep "^$2|" "$FAKE_SLURM/states" 2>/dev/null | while IFS='|' read -r id state; do
      echo "$id|$state|node1"; echo "$id.batch|$state|node1"; done
    shift
  fi
  shift
done
"""


@pytest.fixture
def fake_slurm(tmp_path, monkeypatch) -> Path:
    """Stand-ins for ``sbatch``, ``sacct`` (and ``srun``) on the PATH; their folder (each
    submitted script as ``<id>.sh``; the states ``sacct`` gives in ``states``)."""
    bin_dir, fake = tmp_path / "bin", tmp_path / "sbatch_seen"
    bin_dir.mkdir()
    fake.mkdir()
    (bin_dir / "sbatch").write_text(_SBATCH)
    (bin_dir / "sacct").write_text(_SACCT)
    (bin_dir / "srun").write_text("#!/bin/sh\nexit 1\n")
    for tool in ("sbatch", "sacct", "srun"):
        (bin_dir / tool).chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.setenv("FAKE_SLURM", str(fake))
    return fake


def set_states(fake: Path, states: Dict[str, str]) -> None:
    """What the stand-in ``sacct`` says of each job id."""
    (fake / "states").write_text("".join(f"{i}|{s}\n" for i, s in states.items()))


def sbatch_flags(script: str) -> Dict[str, str]:
    """The ``#SBATCH --key=value`` lines of a submitted script."""
    return dict(re.findall(r"^#SBATCH --([\w-]+)=?(.*)$", script, flags=re.MULTILINE))


def test_study_run_submits_every_step_to_slurm_after_the_steps_it_needs(tmp_path, two_stage_spec, fake_slurm,
                                                                       capsys):
    """``study run --executor slurm`` with a stand-in ``sbatch`` (and ``srun``) on the PATH: one
    sbatch script per step, its resources and its dependency on the jobs it needs; the pickled
    call is the local runner's; a refused submission is one line."""
    submitit = pytest.importorskip("submitit")
    fake = fake_slurm
    out = tmp_path / "study"
    argv = ["study", "run", str(two_stage_spec), "--out", str(out), "--no-shipped", "--executor", "slurm",
            "--device", "cuda", "--slurm-time", "90", "--slurm-cpus", "8", "--slurm-gpus", "1", "--slurm-mem", "32"]
    assert main(argv + ["--slurm-partition", "gpu"]) == 0
    said = capsys.readouterr().out
    assert "study: 6 jobs submitted" in said and "study: queued ->" in said
    ids = json.loads((out / "slurm" / "submitted.json").read_text())["jobs"]
    assert list(ids) == ["train base", "test base on tgt", "train ros", "test ros on tgt", "train edge",
                         "test edge on tgt"]
    flags = {}
    for name, job_id in ids.items():
        script = (fake / f"{job_id}.sh").read_text()
        flags[name] = sbatch_flags(script)
        assert f"submitit.core._submit {out / 'slurm' / '%j'}" in script
    assert {n: f.get("dependency") for n, f in flags.items()} == {
        "train base": None, "test base on tgt": f"afterok:{ids['train base']}", "train ros": None,
        "test ros on tgt": f"afterok:{ids['train ros']}", "train edge": f"afterok:{ids['train base']}",
        "test edge on tgt": f"afterok:{ids['train edge']}:{ids['train base']}"}
    for name, f in flags.items():
        assert (f["partition"], f["time"], f["cpus-per-task"], f["gpus-per-node"], f["mem"]) == \
            ("gpu", "90", "8", "1", "32GB")
        assert f.get("kill-on-invalid-dep") == ("yes" if f.get("dependency") else None)
        assert f["job-name"] == "tiny:" + name.replace(" ", "_") and f["output"] == f"{out}/slurm/%j/%j_0_log.out"
    # the pickled call of a job is the local runner's step on the same request
    from cornerpoint3d.study.slurm import ClusterStep

    delayed = submitit.helpers.DelayedSubmission.load(out / "slurm" / ids["train edge"] /
                                                      f"{ids['train edge']}_submitted.pkl")
    planned = runner.plan(load_study(two_stage_spec), out, None)
    assert isinstance(delayed.function, ClusterStep) and delayed.args[0] is runner._train_step
    assert delayed.args[1].out == str(planned["edge"].folder) and delayed.args[1].device == "cuda"
    requeued = delayed.function.checkpoint(*delayed.args)  # at the time limit: the same call again
    assert isinstance(requeued.function, ClusterStep) and requeued.args == delayed.args
    # submitted again once the first stage is trained and the other jobs were cancelled: what is
    # missing, no longer waiting for it
    planned["base"].folder.mkdir(parents=True)
    planned["base"].checkpoint.write_bytes(b"")
    set_states(fake, {i: "CANCELLED by 0" for i in ids.values()})
    capsys.readouterr()
    assert main(argv + ["--slurm-partition", "gpu"]) == 0
    assert "study: jobs submitted before: 0 queued, 0 running, 1 finished, 5 resubmitted; 0 submitted for the " \
        "first time" in capsys.readouterr().out
    again = json.loads((out / "slurm" / "submitted.json").read_text())["jobs"]
    assert list(again) == ["test base on tgt", "train ros", "test ros on tgt", "train edge", "test edge on tgt"]
    assert not set(again.values()) & set(ids.values())
    assert "dependency" not in (fake / f"{again['train edge']}.sh").read_text()
    assert "dependency" not in (fake / f"{again['test base on tgt']}.sh").read_text()
    set_states(fake, {i: "TIMEOUT" for i in again.values()})
    capsys.readouterr()
    # a refused submission: one line naming the job and sbatch's reason
    assert main(argv + ["--slurm-partition", "nope"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "could not submit test base on tgt: sbatch: error: invalid partition " \
        "specified: nope (submitted before it: none)" in err


def test_study_run_again_leaves_queued_and_running_jobs_and_resubmits_the_ended_ones(tmp_path, two_stage_spec,
                                                                                     fake_slurm, capsys):
    """The same ``study run --executor slurm`` again, the stand-in ``sacct`` giving each earlier
    job a state: the waiting and running ones stay (nothing submitted twice), the failed and
    cancelled ones are submitted again after the jobs still queued that they need."""
    pytest.importorskip("submitit")
    fake, out = fake_slurm, tmp_path / "study"
    argv = ["study", "run", str(two_stage_spec), "--out", str(out), "--no-shipped", "--executor", "slurm"]
    assert main(argv) == 0
    record = out / "slurm" / "submitted.json"
    first = json.loads(record.read_text())["jobs"]
    set_states(fake, {first["train base"]: "RUNNING", first["test base on tgt"]: "PENDING",
                      first["train ros"]: "FAILED", first["test ros on tgt"]: "CANCELLED by 0",
                      first["train edge"]: "OUT_OF_MEMORY", first["test edge on tgt"]: "PENDING"})
    capsys.readouterr()
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "study: jobs submitted before: 1 queued, 1 running, 0 finished, 4 resubmitted; 0 submitted for the " \
        "first time" in said
    assert f"study: train base: job {first['train base']} RUNNING, left running" in said
    assert f"study: test edge on tgt: job {first['test edge on tgt']} PENDING, after a job that ended: " \
           "submitted again" in said
    second = json.loads(record.read_text())["jobs"]
    assert list(second) == list(first)
    kept = {"train base", "test base on tgt"}
    assert {n: second[n] for n in kept} == {n: first[n] for n in kept}
    assert all(second[n] != first[n] for n in second if n not in kept)
    assert len(list(fake.glob("*.sh"))) == 6 + 4  # the 4 ended steps, once each
    deps = {n: sbatch_flags((fake / f"{second[n]}.sh").read_text()).get("dependency") for n in second if n not in kept}
    assert deps == {"train ros": None, "test ros on tgt": f"afterok:{second['train ros']}",
                    "train edge": f"afterok:{first['train base']}",  # the running job's id
                    "test edge on tgt": f"afterok:{second['train edge']}:{first['train base']}"}
    assert (fake / "sacct_calls").read_text().count("\n") == 1  # one sacct call for all the jobs
    # again: every job waiting or running, nothing submitted; the scheduler's word missing: left alone
    set_states(fake, {second["train base"]: "RUNNING", second["train ros"]: "REQUEUED",
                      second["test ros on tgt"]: "PENDING", second["train edge"]: "PENDING",
                      second["test edge on tgt"]: "PENDING"})
    capsys.readouterr()
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "study: jobs submitted before: 4 queued, 1 running, 0 finished, 0 resubmitted, 1 without a state from " \
        "sacct (left alone); 0 submitted for the first time" in said
    assert "study: nothing new to submit: 6 jobs of the study still in the queue" in said
    assert len(list(fake.glob("*.sh"))) == 10 and json.loads(record.read_text())["jobs"] == second
