"""`sim default`: the default data set the recipes train on, OUT/<domain>, the same data the study specs name."""

import hashlib
import json
from pathlib import Path

import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.sim.default_set import DEFAULT_FRAMES, DEFAULT_SEED, DEFAULT_VAL_FRACTION
from cornerpoint3d.sim.generate import generate
from cornerpoint3d.study.runner import ensure_domain
from cornerpoint3d.study.spec import DomainSpec


def _digest(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_sim_default_writes_each_domain_as_generate_does(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["sim", "default", str(out), "--frames", "6", "--domains", "waymo", "nuscenes", "--workers", "1"]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in printed] == ["waymo", "nuscenes", "total"]
    assert "6 frames (train 5, val 1, 6 generated)" in printed[0]
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["nuscenes", "waymo"]  # the folder locks: .NAME.lock
    # the defaults: seed 0 and 200 of 1,200 frames in val, as `sim generate` with those arguments writes
    generate("waymo", tmp_path / "ref", 6, DEFAULT_SEED, DEFAULT_VAL_FRACTION, progress=False)
    assert _digest(out / "waymo") == _digest(tmp_path / "ref")
    assert json.loads((out / "waymo" / "domain.json").read_text())["seed"] == 0
    # a rerun resumes: nothing is generated again
    assert main(["sim", "default", str(out), "--frames", "6", "--domains", "waymo", "--workers", "1"]) == 0
    assert "(train 5, val 1, 0 generated)" in capsys.readouterr().out


def test_study_specs_name_the_same_data(tmp_path):
    """A study domain with the spec's defaults (frames, seed, val share) accepts the folder as its own."""
    spec = DomainSpec("sim-waymo", str(tmp_path / "waymo"), preset="waymo")
    assert (spec.frames, spec.seed, spec.val_fraction) == (DEFAULT_FRAMES, DEFAULT_SEED, DEFAULT_VAL_FRACTION)
    assert main(["sim", "default", str(tmp_path), "--frames", "2", "--domains", "waymo", "--workers", "1"]) == 0
    before = _digest(tmp_path / "waymo")
    ensure_domain(DomainSpec("sim-waymo", str(tmp_path / "waymo"), preset="waymo", frames=2), workers=1)
    assert _digest(tmp_path / "waymo") == before


def test_sim_default_refuses_an_unknown_domain(tmp_path):
    with pytest.raises(SystemExit):
        main(["sim", "default", str(tmp_path), "--domains", "mars"])
