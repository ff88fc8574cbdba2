"""The tests of a study run by worker processes (``study.eval_workers``): how they are shared out,
which jobs a study makes of them, and that a worker's outputs are byte-identical to those of one
test per process while the target's prepared frames are reused."""

from __future__ import annotations

import filecmp
from pathlib import Path

import pytest

from cornerpoint3d.engine import api
from cornerpoint3d.engine.requests import TestRequest
from cornerpoint3d.errors import InputError
from cornerpoint3d.study import runner
from cornerpoint3d.study.runner import missing_steps, study_jobs
from cornerpoint3d.study.spec import load_study
from cornerpoint3d.study.eval_workers import WorkerTests, run_share, shares

from test_study_cluster import two_stage_spec  # noqa: F401 - the fixture

ROOT = Path(__file__).resolve().parents[1]
#: two shipped first stages of different models whose inputs (grid, voxelizer, classes) are the same
CHECKPOINTS = [ROOT / "checkpoints" / "second_sim-waymo.pt", ROOT / "checkpoints" / "centerpoint_sim-waymo.pt"]


def test_shares_are_sorted_contiguous_and_even():
    items = [("k", 1), ("w", 2), ("k", 3), ("n", 4), ("w", 5), ("k", 6), ("n", 7)]
    out = shares(items, lambda i: i[0], 3)
    assert out == [[("k", 1), ("k", 3), ("k", 6)], [("n", 4), ("n", 7)], [("w", 2), ("w", 5)]]
    assert shares(items, lambda i: i[0], 1) == [sorted(items, key=lambda i: i[0])]
    assert [len(s) for s in shares(items, lambda i: i[0], 2)] == [4, 3]
    assert shares(items[:2], lambda i: i[0], 5) == [[("k", 1)], [("w", 2)]]  # never an empty share
    assert shares([], lambda i: i, 2) == []
    with pytest.raises(InputError, match="at least 1"):
        shares(items, lambda i: i[0], 0)


def test_the_tests_waiting_for_no_training_become_one_job_per_slot(tmp_path, two_stage_spec):  # noqa: F811
    spec = load_study(two_stage_spec)
    out = tmp_path / "study"
    planned = runner.plan(spec, out, None)
    planned["base"].folder.mkdir(parents=True)
    planned["base"].checkpoint.write_bytes(b"")  # base trained: its test waits for nothing
    to_train, to_test = missing_steps(spec, planned, out)
    jobs = study_jobs(spec, planned, to_train, to_test, out / "logs", 1, 2, device="cpu")
    assert [(j.name, j.needs) for j in jobs] == [
        ("tests 1/1 (from 1 on tgt)", ()), ("train ros", ()), ("test ros on tgt", ("train ros",)),
        ("train edge", ()), ("test edge on tgt", ("train edge",))]
    share = jobs[0].payload
    assert jobs[0].target is run_share and jobs[0].threads == 1
    folder = runner.test_folder(out, planned["base"], "tgt")
    assert share.tests == (("test base on tgt", runner.evaluation_request(spec, planned["base"], "tgt", folder),
                            out / "logs" / f"{folder.name}.log"),)
    # without test_slots (SLURM, or as before): a job per test
    alone = study_jobs(spec, planned, to_train, to_test, out / "logs", 1, device="cpu")
    assert alone[0].name == "test base on tgt"


def test_workers_claim_each_block_once_and_one_done_early_takes_over(tmp_path, monkeypatch):
    """Every worker holds the whole list and starts at its share; a block (a family's tests) runs
    in the worker that claims it first, so a worker done early goes on with another's blocks."""
    from types import SimpleNamespace

    from cornerpoint3d.study import eval_workers
    from cornerpoint3d.study.eval_workers import claiming_workers, remove_claims

    ran: list = []
    monkeypatch.setattr(eval_workers, "_run_family", lambda todo, inputs: ran.append([t[0] for t in todo]) or [])

    def test(name: str):
        return (name, SimpleNamespace(out=str(tmp_path / "tests" / name)), tmp_path / "logs" / f"{name}.log")

    groups = [[test("a1"), test("a2")], [test("b1"), test("c1")]]
    families = [["A", "A"], ["B", "C"]]
    first, second = claiming_workers(groups, families, tmp_path / "logs")
    assert first.tests == second.tests and first.claims == second.claims is not None
    assert (first.start, second.start) == (0, 2)
    assert run_share(second) == 0  # its share, then on into the first's, which has not started
    assert ran == [["b1"], ["c1"], ["a1", "a2"]]
    ran.clear()
    assert run_share(first) == 0 and ran == []  # every block claimed already
    (tmp_path / "tests" / "b1").mkdir(parents=True)
    (tmp_path / "tests" / "b1" / "metrics.json").write_text("{}")
    (alone,) = claiming_workers([groups[0] + groups[1]], [families[0] + families[1]], tmp_path / "logs")
    assert alone.claims is None and run_share(alone) == 0  # one worker: every test in order, none claimed
    assert ran == [["a1", "a2"], [], ["c1"]]  # b1 finished before: skipped
    remove_claims(tmp_path / "logs")
    assert not list((tmp_path / "logs").glob("test-claims-*"))


@pytest.fixture(scope="module")
def sim_kitti(small_sim_set) -> Path:
    return small_sim_set("kitti", frames=6, seed=3)


def _same_tree(a: Path, b: Path) -> None:
    names = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert names == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file()) and names
    for name in names:  # predictions, ground truth, metrics.json, summary.json
        assert filecmp.cmp(a / name, b / name, shallow=False), name


def test_a_worker_writes_what_one_test_per_process_writes(sim_kitti, tmp_path, capfd):
    requests = {ckpt.stem: (lambda out: TestRequest(str(ckpt), str(sim_kitti), str(out), split="val", device="cpu"))
                for ckpt in CHECKPOINTS}
    for name, request in requests.items():  # today's test step, each on its own
        api.test(request(tmp_path / "alone" / name), echo=False)
    tests = tuple((f"test {name}", request(tmp_path / "shared" / name), tmp_path / "logs" / f"{name}.log")
                  for name, request in requests.items())
    assert run_share(WorkerTests(tests)) == 0
    assert "prepared frames reused 1 times" in capfd.readouterr().out  # the second test read the first's frames
    for name in requests:
        _same_tree(tmp_path / "alone" / name, tmp_path / "shared" / name)
        assert (tmp_path / "shared" / name / "metrics.json").is_file() and (tmp_path / "logs" / f"{name}.log").is_file()
    # a finished test is skipped: the worker of a resumed study runs only what is left
    done = tmp_path / "shared" / CHECKPOINTS[0].stem / "metrics.json"
    stamp = done.stat().st_mtime_ns
    assert run_share(WorkerTests(tests[:1])) == 0
    assert done.stat().st_mtime_ns == stamp and "finished before, skipped" in capfd.readouterr().out


#: a first stage, the EdgeHead built on it, and another first stage reading the same frames
FAMILY = [ROOT / "checkpoints" / f"{n}.pt" for n in ("second_sim-waymo", "second-edgehead_sim-waymo",
                                                     "centerpoint_sim-waymo")]


def _requests(sim_kitti: Path, folder: Path, **options):
    return [TestRequest(str(ckpt), str(sim_kitti), str(folder / ckpt.stem), split="val", device="cpu", **options)
            for ckpt in FAMILY]


def test_a_worker_runs_a_first_stage_and_its_edgehead_in_one_pass(sim_kitti, tmp_path, capfd):
    for request in _requests(sim_kitti, tmp_path / "alone"):
        api.test(request, echo=False)
    logs = [tmp_path / "logs" / f"{c.stem}.log" for c in FAMILY]
    tests = tuple((f"test {c.stem}", r, log) for c, r, log in zip(FAMILY, _requests(sim_kitti, tmp_path / "one"), logs))
    assert run_share(WorkerTests(tests, families=("w", "w", "w"))) == 0
    out = capfd.readouterr().out
    assert "test second_sim-waymo, test second-edgehead_sim-waymo: one pass through their first stage" in out
    assert "prepared frames reused 2 times" in out
    for c in FAMILY:
        _same_tree(tmp_path / "alone" / c.stem, tmp_path / "one" / c.stem)
    for log in logs[:2]:  # the group's output is in each member's log
        assert "tested in one pass through their shared first stage" in log.read_text()
    assert "one pass" not in logs[2].read_text()


def test_tests_share_a_first_stage_only_when_its_maps_are_the_same(sim_kitti, tmp_path):
    from cornerpoint3d.config_compose import parse_set
    from cornerpoint3d.engine.first_stage_sharing import sharing_groups

    runs = [api.resolve_test(r) for r in _requests(sim_kitti, tmp_path / "a")]
    assert sharing_groups(runs) == [[0, 1], [2]]
    # the first stage decoded otherwise: the same maps, so still one pass
    decoded = _requests(sim_kitti, tmp_path / "b", overrides=(parse_set("model.head.postprocess.score_threshold=0.3"),))
    assert sharing_groups([api.resolve_test(decoded[0]), runs[1]]) == [[0, 1]]
    # another batch size, or other frames: each on its own
    batched = _requests(sim_kitti, tmp_path / "c", batch_size=1)
    assert sharing_groups([runs[0], api.resolve_test(batched[1])]) == [[0], [1]]
    fewer = _requests(sim_kitti, tmp_path / "d", limit=2)
    assert sharing_groups([runs[0], api.resolve_test(fewer[1])]) == [[0], [1]]


def test_shares_keep_a_family_together_and_balance_its_weight():
    items = [("k", "a", 1.0), ("k", "a", 0.3), ("k", "b", 1.0), ("k", "b", 0.3), ("n", "c", 1.0), ("n", "c", 0.3)]
    out = shares(items, lambda i: i[:2], 2, family=lambda i: i[:2], weight=lambda i: i[2])
    assert out == [items[:4], items[4:]]  # never a cut inside a family; 2.6 against 1.3 beats 1.3 against 2.6 no worse
    out = shares(items, lambda i: i[:2], 3, family=lambda i: i[:2], weight=lambda i: i[2])
    assert out == [items[:2], items[2:4], items[4:]]
    assert shares(items, lambda i: i[:2], 5, family=lambda i: i[0]) == [items[:4], items[4:]]  # two families only
