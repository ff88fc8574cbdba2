"""benchmarks/study_regen_speed.py: which test outputs of two study folders differ, and the
simulated domains each side generates for itself."""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from study_regen_speed import differing_outputs, fresh_roots  # noqa: E402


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
