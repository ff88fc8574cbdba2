"""Experiment configs: every shipped YAML loads; bad keys, types and values name the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from cornerpoint3d.commands.main import main
from cornerpoint3d.config_compose import parse_set
from cornerpoint3d.config_schema import to_dict
from cornerpoint3d.engine.config import experiment_from_dict, load_experiment

from model_fixtures import recipes
from cornerpoint3d.errors import ConfigError

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
ALL_CONFIGS = recipes()


def test_the_expected_configs_exist():
    names = {str(p.relative_to(CONFIGS)) for p in ALL_CONFIGS}
    for model in ("centerpoint", "cornerpoint3d", "second"):
        for dataset in ("kitti", "nuscenes", "waymo"):
            assert f"paper/{model}_{dataset}.yaml" in names
        assert f"cpu/{model}_sim-waymo.yaml" in names


@pytest.mark.parametrize("path", ALL_CONFIGS, ids=lambda p: str(p.relative_to(CONFIGS)))
def test_shipped_config_loads_and_round_trips(path):
    cfg = load_experiment(path)
    again = experiment_from_dict(to_dict(cfg))
    assert to_dict(again) == to_dict(cfg)
    if path.parent.name == "paper":
        assert cfg.grid.point_range == (-75.2, -75.2, -2.0, 75.2, 75.2, 4.0)
        assert cfg.grid.voxel_size == (0.1, 0.1, 0.15)
        assert cfg.train.batch_size_per_gpu == 4 and cfg.train.grad_clip_norm == 10.0
    model, stage_two = path.name.split("_")[0].partition("-")[::2]
    expected_type = {"cornerpoint3d": "corner_heatmap", "centerpoint": "centre_heatmap", "second": "anchor"}[model]
    assert cfg.model.head.type == expected_type
    assert (cfg.model.msgm is not None) == path.name.startswith("cornerpoint3d")
    # a two-stage config names its RoI stage in the file name, and the first stage it starts from
    assert (cfg.model.roi_head is not None) == bool(stage_two)
    if stage_two:
        assert cfg.model.roi_head.target == ("centre" if stage_two == "refine" else "closest_vertex")
        source = path.stem.split("_", 1)[1] if path.parent.name == "cpu" else None  # paper: --init
        expected = f"checkpoints/{model}_{source}.pt" if source else None
        assert cfg.train.init_from == expected


def test_cpu_configs_build_a_detector():
    from cornerpoint3d.models.build import build_detector

    for path in sorted((CONFIGS / "cpu").glob("*.yaml")):
        cfg = load_experiment(path)
        model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
        assert sum(p.numel() for p in model.parameters()) > 0


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "exp.yaml"
    path.write_text(text)
    return path


MODEL = "model: {vfe: {num_point_features: 3}, head: {type: centre_heatmap}}\n"
BASE = "data: {root: somewhere, point_features: 3}\n" + MODEL


@pytest.mark.parametrize("extra, key", [
    ("train: {epoch: 3}", "train.epoch"),
    ("train: {optimizer: {lr: fast}}", "train.optimizer.lr"),
    ("train: {batch_size_per_gpu: 0}", "batch_size_per_gpu"),
    ("data2: {}", "data2"),
    ("eval: {cs_definition: mine}", "eval.cs_definition"),
    ("grid: {voxel_size: [0.1, 0.1]}", "grid.voxel_size"),
])
def test_bad_values_name_the_key(tmp_path, extra, key):
    path = _write(tmp_path, BASE + extra + "\n")
    with pytest.raises(ConfigError) as err:
        load_experiment(path)
    assert key in str(err.value) and str(path) in str(err.value)


def test_feature_count_must_agree_between_data_and_model(tmp_path):
    path = _write(tmp_path, "data: {root: x, point_features: 4}\n" + MODEL)
    with pytest.raises(ConfigError, match="point_features"):
        load_experiment(path)


def test_source_formats_other_than_kitti_layout_need_a_domain(tmp_path):
    path = _write(tmp_path, "data: {root: x, format: waymo_processed, info_file: i.pkl}\n"
                            + MODEL)
    with pytest.raises(ConfigError, match="domain"):
        load_experiment(path)


def test_train_cli_reports_a_bad_config_and_exits_1(tmp_path, capsys):
    bad = _write(tmp_path, BASE + "train: {epoch: 3}\n")
    assert main(["train", str(bad), "--out", str(tmp_path / "run")]) == 1
    err = capsys.readouterr().err
    assert "train.epoch" in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()
    broken = _write(tmp_path, "data: [unclosed\n")
    assert main(["train", str(broken), "--out", str(tmp_path / "run")]) == 1
    assert "not valid YAML" in capsys.readouterr().err
    assert main(["train", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "run")]) == 1
    assert "cannot read config" in capsys.readouterr().err


def test_a_set_inside_an_absent_optional_section_is_refused_by_name(tmp_path, capsys):
    """One key inside model.roi_head would make a one-stage config two-stage with every other
    EdgeHead key at its default; the line names the section and the way to give it."""
    one_stage = CONFIGS / "cpu" / "cornerpoint3d_sim-waymo.yaml"
    with pytest.raises(ConfigError, match=r"--set model\.roi_head\.first_stage_precision=auto: the config has no "
                                          r"model\.roi_head section.*--set 'model\.roi_head=\{\.\.\.\}'"):
        load_experiment(one_stage, [parse_set("model.roi_head.first_stage_precision=auto")])
    with pytest.raises(ConfigError, match=r"no model\.msgm section"):
        load_experiment(CONFIGS / "cpu" / "centerpoint_sim-waymo.yaml", [parse_set("model.msgm.kernel_sizes=[3]")])
    code = main(["train", str(one_stage), "--out", str(tmp_path / "run"), "--iterations", "1",
                 "--set", "model.roi_head.first_stage_precision=auto"])
    assert code != 0 and "no model.roi_head section" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_a_set_may_give_an_optional_section_whole_or_set_into_a_present_one():
    cfg = load_experiment(CONFIGS / "cpu" / "cornerpoint3d_sim-waymo.yaml",
                          [parse_set("model.roi_head={type: edgehead}"), parse_set("model.roi_head.fc_channels=64")])
    assert cfg.model.roi_head is not None and cfg.model.roi_head.fc_channels == 64
    cfg = load_experiment(CONFIGS / "cpu" / "cornerpoint3d-edge_sim-waymo.yaml",
                          [parse_set("model.roi_head.first_stage_precision=auto"), parse_set("train.optimizer.fused=true")])
    assert cfg.model.roi_head.first_stage_precision == "auto" and cfg.train.optimizer.fused
