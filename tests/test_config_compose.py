"""Config composition: ``_base_`` files, deep merge, ``~`` restores a default, ``--set`` overrides;
the shipped configs resolve exactly as they did before they became bases + diffs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.config_compose import apply_overrides, deep_merge, load_composed, parse_set
from cornerpoint3d.config_schema import to_dict
from cornerpoint3d.engine.config import check_test_time_overrides, load_experiment
from cornerpoint3d.errors import ConfigError

from model_fixtures import recipes

ROOT = Path(__file__).resolve().parent.parent
SNAPSHOT = Path(__file__).resolve().parent / "data" / "resolved_configs.json"
#: recipes written after the snapshot was taken (no earlier form to keep)
ADDED_AFTER_THE_SNAPSHOT = {"configs/cpu/second_sim-waymo.yaml", "configs/paper/second_kitti.yaml",
                            "configs/paper/second_nuscenes.yaml", "configs/paper/second_waymo.yaml",
                            "configs/cpu/second-refine_sim-waymo.yaml",
                            *(f"configs/cpu/{m}_sim-waymo.yaml" for m in ("second-edgehead", "centerpoint-edgehead",
                                                                          "cornerpoint3d-edge")),
                            *(f"configs/paper/{m}_{d}.yaml" for m in ("second-edgehead", "centerpoint-edgehead",
                                                                       "cornerpoint3d-edge")
                              for d in ("kitti", "nuscenes", "waymo"))}




def test_every_shipped_config_resolves_to_its_snapshot():
    """The configs were rewritten as bases + diffs while models train from them (a resumed run
    compares configs): each must resolve to the dict it had before (tests/data snapshot, in the
    schema of that time: migrated by ``engine.config_migration`` and read through today's schema,
    as a checkpoint's is, so a key added since with its default, ``model.roi_head``, fills in).
    A deliberate change to a recipe or a schema default must regenerate the snapshot."""
    from cornerpoint3d.engine.config import stored_experiment

    snapshot = json.loads(SNAPSHOT.read_text())
    names = [str(p.relative_to(ROOT)) for p in recipes()]
    assert sorted(snapshot) == [n for n in names if n not in ADDED_AFTER_THE_SNAPSHOT]
    for name in snapshot:
        resolved = json.loads(json.dumps(to_dict(load_experiment(ROOT / name))))
        assert "anchor" in snapshot[name]["model"]["head"]  # the old schema
        assert resolved == json.loads(json.dumps(to_dict(stored_experiment(snapshot[name])))), name


def test_the_recipes_name_bases():
    import yaml

    for path in recipes():
        assert "_base_" in yaml.safe_load(path.read_text()), path


def test_deep_merge_mappings_recurse_lists_and_scalars_replace_null_deletes():
    base = {"a": {"b": 1, "c": [1, 2], "d": {"e": 1}}, "f": 2}
    over = {"a": {"c": [3], "d": {"g": 4}}, "f": None, "h": {"i": None, "j": 5}}
    assert deep_merge(base, over) == {"a": {"b": 1, "c": [3], "d": {"e": 1, "g": 4}}, "h": {"j": 5}}
    assert base == {"a": {"b": 1, "c": [1, 2], "d": {"e": 1}}, "f": 2}  # unchanged
    assert deep_merge({"a": 1}, {"a": {"b": 2}}) == {"a": {"b": 2}}
    assert deep_merge({"a": {"b": 2}}, {"a": 1}) == {"a": 1}


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_bases_resolve_relative_to_the_file_in_order(tmp_path):
    _write(tmp_path, "b/one.yaml", "x: 1\ny: {a: 1, b: 1}\n")
    _write(tmp_path, "b/two.yaml", "_base_: one.yaml\ny: {b: 2}\nz: [1, 2]\n")
    _write(tmp_path, "c/three.yaml", "y: {a: 3}\n")
    top = _write(tmp_path, "top.yaml", "_base_: [b/two.yaml, c/three.yaml]\nz: [9]\n")
    assert load_composed(top) == {"x": 1, "y": {"a": 3, "b": 2}, "z": [9]}


def test_null_in_a_diff_restores_the_schema_default(tmp_path):
    _write(tmp_path, "base.yaml", "data: {root: r, point_features: 3}\n"
                                  "model: {vfe: {num_point_features: 3}, head: {type: centre_heatmap}}\n"
                                  "eval: {split: test, batch_size: 7}\n")
    top = _write(tmp_path, "top.yaml", "_base_: base.yaml\neval: {split: ~}\n")
    cfg = load_experiment(top)
    assert cfg.eval.split == "val" and cfg.eval.batch_size == 7


@pytest.mark.parametrize("files, message", [
    ({"a.yaml": "_base_: b.yaml\n", "b.yaml": "_base_: a.yaml\n"}, "cycle"),
    ({"a.yaml": "_base_: a.yaml\n"}, "cycle"),
    ({"a.yaml": "_base_: missing.yaml\n"}, "does not exist"),
    ({"a.yaml": "_base_: [b.yaml, 3]\n", "b.yaml": "x: 1\n"}, "list of file names"),
    ({"a.yaml": "_base_: b.yaml\n", "b.yaml": "[1, 2]\n"}, "mapping at the top level"),
    ({"a.yaml": "_base_: b.yaml\n", "b.yaml": "x: [1\n"}, "not valid YAML"),
])
def test_bad_bases_are_one_line_errors_naming_the_file(tmp_path, files, message):
    for name, text in files.items():
        _write(tmp_path, name, text)
    with pytest.raises(ConfigError, match=message) as err:
        load_composed(tmp_path / "a.yaml")
    assert str(tmp_path) in str(err.value) and "\n" not in str(err.value)


def test_a_diamond_of_bases_is_not_a_cycle(tmp_path):
    _write(tmp_path, "root.yaml", "x: 1\n")
    _write(tmp_path, "l.yaml", "_base_: root.yaml\nl: 1\n")
    _write(tmp_path, "r.yaml", "_base_: root.yaml\nr: 1\n")
    assert load_composed(_write(tmp_path, "a.yaml", "_base_: [l.yaml, r.yaml]\n")) == {"x": 1, "l": 1, "r": 1}


@pytest.mark.parametrize("text, parsed", [
    ("eval.split=test", (("eval", "split"), "test")),
    ("model.head.score_threshold=0.2", (("model", "head", "score_threshold"), 0.2)),
    ("grid.voxel_size=[0.2, 0.2, 0.3]", (("grid", "voxel_size"), [0.2, 0.2, 0.3])),
    ("model.msgm={kernel_sizes: [1, 3]}", (("model", "msgm"), {"kernel_sizes": [1, 3]})),
    ("train.amp=true", (("train", "amp"), True)),
    ("eval.split=~", (("eval", "split"), None)),
])
def test_parse_set(text, parsed):
    assert parse_set(text) == parsed


@pytest.mark.parametrize("text", ["eval.split", "=3", "a..b=1", "a.b=", "a.b=[1"])
def test_parse_set_refuses_malformed_overrides(text):
    with pytest.raises(ValueError):
        parse_set(text)


def test_set_overrides_apply_after_the_file():
    path = ROOT / "configs" / "cpu" / "centerpoint_sim-waymo.yaml"
    sets = [parse_set("model.head.postprocess.score_threshold=0.3"), parse_set("train.iterations=7"),
            parse_set("model.msgm={}"), parse_set("eval.num_workers=~")]
    cfg = load_experiment(path, sets)
    assert cfg.model.head.postprocess.score_threshold == 0.3 and cfg.train.iterations == 7
    assert cfg.model.msgm is not None and cfg.eval.num_workers == 2  # the schema default
    assert cfg.model.head.head_channels == 32  # the rest of the file kept
    assert apply_overrides({"a": {"b": 1}}, [parse_set("a.c=2")]) == {"a": {"b": 1, "c": 2}}


def test_an_unknown_set_key_is_the_schema_error_naming_the_file():
    path = ROOT / "configs" / "cpu" / "centerpoint_sim-waymo.yaml"
    with pytest.raises(ConfigError, match=r"unknown key 'model\.head\.score_treshold'") as err:
        load_experiment(path, [parse_set("model.head.score_treshold=0.3")])
    assert str(path) in str(err.value)


def test_train_cli_reports_a_bad_set_key_and_exits_1(tmp_path, capsys):
    path = ROOT / "configs" / "cpu" / "centerpoint_sim-waymo.yaml"
    assert main(["train", str(path), "--out", str(tmp_path / "run"), "--set", "train.epoch=3"]) == 1
    err = capsys.readouterr().err
    assert "unknown key 'train.epoch'" in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_train_cli_refuses_a_malformed_set(tmp_path, capsys):
    path = ROOT / "configs" / "cpu" / "centerpoint_sim-waymo.yaml"
    with pytest.raises(SystemExit) as ex:
        main(["train", str(path), "--out", str(tmp_path / "run"), "--set", "train.epochs"])
    assert ex.value.code == 2 and "KEY=VALUE" in capsys.readouterr().err


@pytest.mark.parametrize("key, allowed", [
    ("eval.split", True), ("eval", True), ("model.head.postprocess.score_threshold", True),
    ("model.head.postprocess", True), ("model.roi_head.proposals.pre_max", True), ("model.roi_head.proposals.train", False),
    ("model.head.score_threshold", True), ("model.head.nms_post_max", True),  # older spellings, checked as today's
    ("data.max_voxels_test", True), ("model.head.head_channels", False), ("model.backbone_3d.channels", False),
    ("model.head", False), ("grid.voxel_size", False), ("data.class_names", False), ("evaluation.x", False),
    ("model.head.iou_score_beta", True), ("model.head.iou_score", False), ("model.head.heading_coding", False),
])
def test_test_time_overrides_are_limited_to_what_acts_after_the_weights(key, allowed):
    sets = [parse_set(f"{key}=1")]
    if allowed:
        check_test_time_overrides(sets)
    else:
        with pytest.raises(ConfigError, match=f"--set {key}: cannot change at test time"):
            check_test_time_overrides(sets)


def test_test_set_changes_the_stored_config_of_a_checkpoint():
    import torch

    from cornerpoint3d.engine.inference import load_trained_model

    ckpt = ROOT / "checkpoints" / "centerpoint_sim-waymo.pt"
    sets = [parse_set("model.head.postprocess.score_threshold=0.35"), parse_set("eval.split=test")]
    model, cfg = load_trained_model(ckpt, torch.device("cpu"), sets)
    assert cfg.model.head.postprocess.score_threshold == 0.35 and cfg.eval.split == "test"
    assert model.dense_head.cfg.postprocess.score_threshold == 0.35  # the decoding uses it
    with pytest.raises(ConfigError, match="model.head.head_channels: cannot change at test time"):
        load_trained_model(ckpt, torch.device("cpu"), [parse_set("model.head.head_channels=8")])
