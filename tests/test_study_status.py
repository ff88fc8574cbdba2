"""``study status``: each training's and test's state read from a study folder, and who holds a lock."""

from __future__ import annotations

import dataclasses
import json
import os
import shlex
from pathlib import Path

import pytest

from cornerpoint3d import folder_lock
from cornerpoint3d.commands.main import main
from cornerpoint3d.engine.checkpoint import CheckpointDirectory
from cornerpoint3d.folder_lock import hold_folder, lock_holder
from cornerpoint3d.study import runner
from cornerpoint3d.study.spec import load_study
from cornerpoint3d.study.status import render_status, study_status
from test_engine_cli import _tiny_config
from test_study import _spec


def _study(tmp_path: Path):
    """A spec of three runs (base, ros, and base trained longer) and its planned runs in ``tmp_path / out``."""
    config = _tiny_config(tmp_path, tmp_path / "src")
    spec_path = _spec(tmp_path, config, body=f"  longer: {{config: {config}, source: src, iterations: 3}}",
                      tables="  - {name: u, title: more, target: tgt, rows: [base, longer]}")
    spec = load_study(spec_path)
    out = tmp_path / "out"
    return spec_path, spec, out, runner.plan(spec, out, shipped=None)


def _stopped_at(folder: Path, iteration: int, total: int, seconds: float) -> None:
    """A run folder with a checkpoint at ``iteration`` of ``total`` and log rows up to one iteration
    later, the last of ``seconds`` an iteration (then a torn row)."""
    CheckpointDirectory(folder / "checkpoints").save({"model": {}, "config": {}, "iteration": iteration,
                                                      "total_iterations": total}, iteration)
    (folder / "train_log.csv").write_text("iteration,epoch,lr,beta1,grad_norm,seconds_per_iteration,loss/loss\n"
                                          f"{iteration},0,0.1,0.9,1.0,{seconds * 2},1.0\n"
                                          f"{iteration + 1},0,0.1,0.9,1.0,{seconds},1.0\n{iteration + 2},0,0.")


def test_each_training_and_test_is_read_in_its_state(tmp_path):
    spec_path, spec, out, planned = _study(tmp_path)
    base, ros, longer = planned["base"], planned["ros"], planned["longer"]
    base.folder.mkdir(parents=True)
    (base.folder / "model.pt").write_bytes(b"")  # done: the run folder holds the model
    _stopped_at(ros.folder, 3, 10, 0.5)
    done_test = runner.test_folder(out, base, "tgt")
    done_test.mkdir(parents=True)
    (done_test / "metrics.json").write_text("{}")

    status = study_status(spec, out, shipped=None)
    states = {t.name: t for t in status.trainings}
    assert set(states) == {"base", "ros", "longer"} and status.holder is None
    assert states["base"].state == "done" and states["longer"].state == "waiting"
    stopped = states["ros"]
    assert (stopped.state, stopped.iteration, stopped.total, stopped.holder) == ("stopped", 3, 10, None)
    assert stopped.minutes_left is None  # nobody trains it: no time left to give
    assert status.tests["done"] == [done_test.name] and len(status.tests["waiting"]) == 2
    assert status.domains == {"src": False, "tgt": False}  # neither generated yet

    with hold_folder(out), hold_folder(ros.folder), hold_folder(runner.test_folder(out, longer, "tgt")):
        status = study_status(spec, out, shipped=None)
        text = render_status(status)
    running = {t.name: t for t in status.trainings}["ros"]
    assert (running.state, running.holder, running.seconds_per_iteration) == ("running", os.getpid(), 0.5)
    assert running.iteration == 4  # as far as it has logged (the torn last row not read)
    assert running.minutes_left == round(6 * 0.5 / 60, 1)
    assert status.holder == os.getpid() and status.tests["running"] == [runner.test_folder(out, longer, "tgt").name]
    assert status.counts() == {"trainings": {"done": 1, "reused": 0, "running": 1, "stopped": 0, "waiting": 1},
                               "tests": {"done": 1, "running": 1, "waiting": 1}}
    assert f"`study run` is working in it (process {os.getpid()})" in text
    assert "trainings: 1 of 3 done, 1 running, 1 waiting" in text and "tests: 1 of 3 done, 1 running, 1 waiting" in text
    assert f"running  {ros.run_id} (process {os.getpid()}): iteration 4 of 10 (40 %), 0.50 s/it" in text
    assert "domains: 0 of 2 ready (src, tgt to generate)" in text


def test_a_waiting_training_is_estimated_from_finished_ones_of_its_recipe(tmp_path):
    spec_path, spec, out, planned = _study(tmp_path)
    base = planned["base"].folder
    base.mkdir(parents=True)
    (base / "model.pt").write_bytes(b"")
    (base / "train_log.csv").write_text("iteration,epoch,lr,beta1,grad_norm,seconds_per_iteration,loss/loss\n"
                                        "4,0,0.1,0.9,1.0,450,1.0\n10,0,0.1,0.9,1.0,300,1.0\n")  # 4 x 450 + 6 x 300 s
    status = study_status(spec, out, shipped=None)
    left = {t.name: t.minutes_left for t in status.trainings}
    assert left == {"base": None, "ros": 60.0, "longer": None}  # ros: base's config and source; longer: more iterations
    assert ("time left: about 1.0 h of training, and 1 training of a config and source that no finished training "
            "shares (no estimate)") in render_status(status)


def test_a_reused_training_counts_as_done(tmp_path):
    spec_path, spec, out, planned = _study(tmp_path)
    status = study_status(spec, out, shipped=None)
    reused = dataclasses.replace(status, trainings=[dataclasses.replace(t, state="reused") for t in status.trainings])
    assert "trainings: 3 of 3 done (3 reused)\n" in render_status(reused)


def test_the_command_reads_the_spec_study_run_recorded(tmp_path, capsys):
    spec_path, spec, out, planned = _study(tmp_path)
    out.mkdir()
    assert main(["study", "status", str(out), "--no-shipped"]) == 1
    assert "not a study folder (no study.json)" in capsys.readouterr().err
    (out / "study.json").write_text(json.dumps({"spec": str(spec_path), "name": "tiny", "runs": {}}))
    _stopped_at(planned["ros"].folder, 2, 8, 1.0)
    assert main(["study", "status", str(out), "--no-shipped"]) == 0
    text = capsys.readouterr().out
    assert "no `study run` in it" in text and f"stopped  {planned['ros'].run_id}: iteration 2 of 8 (25 %)" in text
    assert main(["study", "status", str(out), "--no-shipped", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["counts"]["trainings"] == {"done": 0, "reused": 0, "running": 0, "stopped": 1, "waiting": 2}
    assert [t["state"] for t in record["trainings"]] == ["waiting", "stopped", "waiting"]


@pytest.mark.skipif(not folder_lock.LOCKS_TABLE.is_file(), reason="no /proc/locks (not Linux)")
def test_a_lock_holder_is_named_without_taking_the_lock(tmp_path, monkeypatch):
    folder = tmp_path / "run"
    assert lock_holder(folder) is None  # no lock file yet
    with hold_folder(folder):
        assert lock_holder(folder) == os.getpid()
        with hold_folder(folder / "inner"):  # another folder's lock is not this one's
            assert lock_holder(folder) == os.getpid()
    assert lock_holder(folder) is None  # the file stays, naming the last holder, but nobody holds it
    # without /proc/locks: the PID the lock file names, while that process lives
    monkeypatch.setattr(folder_lock, "LOCKS_TABLE", tmp_path / "no_such_table")
    assert lock_holder(folder) == os.getpid()  # this process still lives
    folder_lock.lock_path(folder).write_text("999999999\n")
    assert lock_holder(folder) is None


def test_study_run_names_the_status_command_with_its_own_release_flags(tmp_path):
    from cornerpoint3d.commands.main import build_parser

    out = tmp_path / "my study"
    assert runner.status_command(out) == f"cornerpoint3d study status '{out}'"
    assert runner.status_command(out, None) == f"cornerpoint3d study status '{out}' --no-shipped"
    line = runner.status_command(out, tmp_path / "rel", {"tgt": "/data/kitti"})
    argv = shlex.split(line)[1:]
    args = build_parser(argv).parse_args(argv)
    assert (args.study_command, args.folder, args.checkpoints, args.root) == (
        "status", str(out), str(tmp_path / "rel"), ["tgt=/data/kitti"])
