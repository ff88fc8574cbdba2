"""benchmarks/study_regen_speed.py: which test outputs of two study folders differ, the
simulated domains each side generates for itself, and the baseline's copy of the spec."""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from study_regen_speed import baseline_spec, differing_outputs, fresh_roots  # noqa: E402


def _test_output(study: Path, data: str, boxes: str) -> None:
    folder = study / "tests" / "base__tgt"
    (folder / "predictions").mkdir(parents=True)
    (folder / "predictions" / "000000.txt").write_text(boxes)
    (folder / "summary.json").write_text(json.dumps({"frames": 1, "data": data}))


def test_outputs_compare_byte_for_byte_but_for_the_domain_path_a_side_generated(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    _test_output(a, "/tmp/side-a/tgt", "Car 0 0 0\n")
    _test_output(b, "/tmp/side-b/tgt", "Car 0 0 0\n")
    _test_output(c, "/tmp/side-a/tgt", "Car 0 0 1\n")
    assert differing_outputs(a, b) == ["tests/base__tgt/summary.json"]
    assert differing_outputs(a, b, own_domains=True) == []
    assert differing_outputs(a, c, own_domains=True) == ["tests/base__tgt/predictions/000000.txt"]


def test_each_simulated_domain_not_given_gets_a_folder_of_the_side(tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("domains:\n  src: {root: data/sim/waymo, preset: waymo}\n"
                    "  tgt: {root: data/sim/kitti, preset: kitti}\n  real: {root: /data/kitti, domain: kitti}\n")
    assert fresh_roots(spec, ["tgt=/elsewhere"], tmp_path / "side") == [f"src={tmp_path / 'side' / 'src'}"]


def test_the_baseline_reads_the_paper_study_without_its_publish_only_keys(tmp_path, monkeypatch):
    """The paper study names release files; the baseline's copy leaves them out and plans the
    same runs, ids and tests (a spec without them is read as it is)."""
    from cornerpoint3d.study import runner
    from cornerpoint3d.study.spec import load_study

    monkeypatch.chdir(ROOT)
    paper = ROOT / "configs" / "studies" / "paper.yaml"
    copy = baseline_spec(paper, tmp_path)
    assert copy != paper and "release" not in copy.read_text() and "release:" in paper.read_text()
    a, b = load_study(paper), load_study(copy)
    assert {n: r.release for n, r in b.runs.items() if r.release} == {}
    plan_a, plan_b = runner.plan(a, tmp_path / "study", None), runner.plan(b, tmp_path / "study", None)
    assert {n: p.run_id for n, p in plan_a.items()} == {n: p.run_id for n, p in plan_b.items()}
    assert a.evaluations() == b.evaluations() and [t.name for t in a.tables] == [t.name for t in b.tables]
    small = ROOT / "benchmarks" / "study_regen_small.yaml"
    assert baseline_spec(small, tmp_path) == small.resolve()
