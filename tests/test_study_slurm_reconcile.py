"""A second ``study run --executor slurm``: the earlier jobs sorted by the state the scheduler
gives (a stand-in lookup), the waiting and running ones kept, the ended ones submitted again
once each, the new jobs depending on the kept jobs' ids (no submitit needed)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List, Sequence

import pytest

from cornerpoint3d.errors import InputError
from cornerpoint3d.study.slurm import SlurmOptions, job_parameters, submit_jobs
from cornerpoint3d.study.slurm_reconcile import read_submitted, reconcile

from test_study_cluster import _FakeExecutor, _jobs, _ok

#: the graph of unfinished steps, each with the state of its earlier job (None: never submitted)
_STEPS = [("train a", (), "RUNNING"), ("test a", ("train a",), "PENDING"), ("test a2", ("train a",), None),
          ("train b", (), "FAILED"), ("test b", ("train b",), "PENDING"), ("train c", (), "TIMEOUT"),
          ("test c", ("train c",), None), ("train d", (), "CANCELLED by 1234"), ("train e", (), None),
          ("train f", (), "OUT_OF_MEMORY"), ("train g", (), "REQUEUED"), ("test g", ("train g",), "PENDING"),
          ("train h", (), "NODE_FAIL"), ("train i", (), "COMPLETING"), ("train j", (), "UNKNOWN")]


def _previous() -> Dict[str, str]:
    ids = {name: str(900 + i) for i, (name, _, state) in enumerate(_STEPS) if state is not None}
    return dict(ids, **{"train done": "899"})  # a step finished since: no job any more


class _Lookup:
    """Stands in for sacct: the states of ``_STEPS`` by id; records what it is asked."""

    def __init__(self) -> None:
        self.asked: List[List[str]] = []

    def __call__(self, ids: Sequence[str]) -> Dict[str, str]:
        self.asked.append(list(ids))
        by_id = {_previous()[name]: state for name, _, state in _STEPS if state is not None}
        return {i: by_id[i] for i in ids if by_id[i] != "UNKNOWN"}  # sacct lists no unknown job


def test_earlier_jobs_are_kept_while_waiting_or_running_and_submitted_again_once_ended():
    jobs = _jobs(*[(name, _ok, needs) for name, needs, _ in _STEPS])
    lookup, said = _Lookup(), []
    previous = _previous()
    state = reconcile(jobs, previous, lookup, said.append)
    assert lookup.asked == [[previous[j.name] for j in jobs if j.name in previous]]  # once, the unfinished only
    assert state.kept == {n: previous[n] for n in ("train a", "test a", "train g", "test g", "train i", "train j")}
    assert state.resubmit == ["train b", "test b", "train c", "train d", "train f", "train h"]
    assert state.counts == {"queued": 3, "running": 2, "finished": 1, "resubmitted": 6, "unknown": 1}
    assert "study: train d: job 907 CANCELLED before the step finished: submitted again" in said
    assert "study: test b: job 904 PENDING, after a job that ended: submitted again" in said
    assert "study: train j: no state of job 914 from sacct, left alone (once it has ended, drop its line from " \
           "submitted.json to submit the step again)" in said
    assert state.summary(3) == ("study: jobs submitted before: 3 queued, 2 running, 1 finished, 6 resubmitted, "
                                "1 without a state from sacct (left alone); 3 submitted for the first time")

    executor = _FakeExecutor()
    got = submit_jobs(jobs, executor, lambda job, after: job_parameters(SlurmOptions(), job.name, after),
                      said.append, state.kept)
    assert list(got) == ["test a2", "train b", "test b", "train c", "test c", "train d", "train e", "train f",
                         "train h"]  # each ended or new step once, none of the kept ones
    deps = {s["job_name"]: s["dependency"] for s in executor.submitted}
    assert deps["test a2"] == f"afterok:{previous['train a']}"  # the running job's id
    assert deps["test b"] == f"afterok:{got['train b'].job_id}" and deps["test c"] == f"afterok:{got['train c'].job_id}"
    assert deps["train b"] is None


def test_without_earlier_jobs_nothing_is_asked():
    lookup = _Lookup()
    state = reconcile(_jobs(("train a", _ok, ())), {}, lookup, lambda _: None)
    assert lookup.asked == [] and state.kept == {} and state.resubmit == []


def test_the_record_of_earlier_jobs_is_read_or_named(tmp_path: Path):
    path = tmp_path / "submitted.json"
    assert read_submitted(path) == {}
    path.write_text(json.dumps({"jobs": {"train a": "12", "test a": 13}}))
    assert read_submitted(path) == {"train a": "12", "test a": "13"}
    for text in ("[1, 2]", '{"jobs": ["12"]}', "{", '{"jobs": {"train a": null}}'):
        path.write_text(text)
        with pytest.raises(InputError, match=f"^{path}: jobs: not a map of study steps to SLURM job ids$"):
            read_submitted(path)
