"""Small hostile or broken config files: bounded work and one-line errors naming the file or key."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.config_compose import MAX_BASE_DEPTH, load_composed, parse_set
from cornerpoint3d.engine.config import load_experiment
from cornerpoint3d.errors import ConfigError

from test_engine_cli import _tiny_config


def _alias_bomb(levels: int) -> str:
    """``levels`` levels of ten aliases each: a few hundred bytes standing for 10**levels values
    (mappings, which composing merges key by key)."""
    lines = ["a0: &a0 {" + ", ".join(f"x{i}: 1" for i in range(10)) + "}"]
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} {{" + ", ".join(f"k{i}: *a{k - 1}" for i in range(10)) + "}")
    return "\n".join(lines) + "\n"


def test_aliases_that_expand_past_the_bound_are_refused_at_once(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(_alias_bomb(6))  # 10**6 values from ~300 bytes
    start = time.perf_counter()
    with pytest.raises(ConfigError, match="aliases expand to more than") as err:
        load_composed(path)
    assert time.perf_counter() - start < 2.0
    assert str(err.value).startswith(f"{path}:")


def test_a_nine_level_alias_bomb_does_not_hang_train(tmp_path, capsys):
    text = _alias_bomb(9)
    path = tmp_path / "bomb.yaml"
    path.write_text(text)
    assert len(text.encode()) < 1200
    start = time.perf_counter()
    assert main(["train", str(path), "--out", str(tmp_path / "run"), "--device", "cpu"]) == 1
    assert time.perf_counter() - start < 10.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "aliases expand" in err[0]


def test_aliases_within_the_bound_still_load(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text("grid: &g {voxel_size: [0.4, 0.4, 0.3]}\nother: *g\n")
    assert load_composed(path)["other"] == {"voxel_size": [0.4, 0.4, 0.3]}


def test_an_alias_bomb_in_a_set_value_is_refused():
    with pytest.raises(ValueError, match="aliases expand"):
        parse_set("description=" + "{" + _alias_bomb(7).replace("\n", ", ").rstrip(", ") + "}")


def test_a_long_chain_of_bases_is_refused_naming_the_depth(tmp_path):
    depth = MAX_BASE_DEPTH + 8
    for k in range(depth):
        body = f"_base_: c{k + 1}.yaml\n" if k + 1 < depth else ""
        (tmp_path / f"c{k}.yaml").write_text(body + f"k{k}: {k}\n")
    with pytest.raises(ConfigError, match=rf"chains more than {MAX_BASE_DEPTH} files deep"):
        load_composed(tmp_path / "c0.yaml")


def test_a_chain_within_the_limit_composes(tmp_path):
    for k in range(5):
        body = f"_base_: c{k + 1}.yaml\n" if k < 4 else ""
        (tmp_path / f"c{k}.yaml").write_text(body + f"k{k}: {k}\n")
    assert load_composed(tmp_path / "c0.yaml") == {f"k{k}": k for k in range(5)}


def test_a_config_that_is_not_utf8_names_the_file_and_line(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"description: ok\ntrain: {seed: 1}  # caf\xe9\n")
    with pytest.raises(ConfigError, match=r"not UTF-8 text \(byte 0xe9") as err:
        load_composed(path)
    assert str(err.value).startswith(f"{path}:2: ")


@pytest.mark.parametrize("key, value", [
    ("train.optimizer.lr", ".nan"), ("train.optimizer.lr", ".inf"), ("train.grad_clip_norm", "-.inf"),
    ("eval.alpha", ".nan"), ("grid.voxel_size", "[0.4, .nan, 0.3]"),
])
def test_nan_or_inf_numbers_are_refused_naming_the_key(tmp_path, key, value):
    cfg = _tiny_config(tmp_path, tmp_path / "data")
    with pytest.raises(ConfigError, match=rf"'{key.replace('.', chr(92) + '.')}(\[1\])?' must be a finite number"):
        load_experiment(cfg, [parse_set(f"{key}={value}")])


def test_nan_in_the_file_is_refused_too(tmp_path):
    cfg = _tiny_config(tmp_path, tmp_path / "data")
    text = cfg.read_text().replace("train: {iterations: 2,", "train: {optimizer: {lr: .nan}, iterations: 2,")
    cfg.write_text(text)
    with pytest.raises(ConfigError, match=r"'train\.optimizer\.lr' must be a finite number, got nan") as err:
        load_experiment(cfg)
    assert str(err.value).startswith(f"{cfg}:")


def test_a_negative_seed_is_refused_in_the_file_and_by_set(tmp_path, capsys):
    cfg = _tiny_config(tmp_path, tmp_path / "data")
    with pytest.raises(ConfigError, match=r"'train': 'seed' must be >= 0, got -1"):
        load_experiment(cfg, [parse_set("train.seed=-1")])
    assert main(["train", str(cfg), "--out", str(tmp_path / "run"), "--device", "cpu",
                 "--set", "train.seed=-1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'seed' must be >= 0" in err[0]
    assert not (tmp_path / "run").exists()
