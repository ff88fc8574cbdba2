"""Configs in the older key spellings still load (``engine.config_migration``): stored checkpoints,
user YAML (file by file) and ``--set`` keys; one post-processing section per head, partial
sections keep the head's defaults; one spelling (``centre``) in every config key."""

from __future__ import annotations

import copy
import dataclasses
import typing
from pathlib import Path

import pytest
import torch
import yaml

from cornerpoint3d.config_compose import parse_set
from cornerpoint3d.config_schema import from_dict, to_dict
from cornerpoint3d.engine.config import (ExperimentConfig, check_test_time_overrides, load_experiment,
                                         stored_experiment)
from cornerpoint3d.engine.config_migration import RENAMED_KEYS, migrate_config, rename_old_keys, renamed_key
from cornerpoint3d.errors import ConfigError
from cornerpoint3d.models.config import DetectorConfig, PostProcessConfig

ROOT = Path(__file__).resolve().parents[1]
SECOND_EDGE = ROOT / "configs" / "cpu" / "second-edgehead_sim-waymo.yaml"


def _old_style() -> dict:
    """A stored config dict as checkpoints hold them before the ``postprocess`` sections."""
    return {"data": {"root": "x", "class_names": ["Car"], "point_features": 3},
            "model": {"name": "second-edgehead", "vfe": {"num_point_features": 3},
                      "head": {"type": "anchor", "anchors": [{"name": "Car", "size": [4, 2, 1.5], "bottom": 0}],
                               "score_threshold": 0.2, "nms_iou_threshold": 0.05, "nms_pre_max": 1000,
                               "nms_post_max": 50, "post_center_margin": 1.5},
                      "roi_head": {"type": "edgehead", "score_threshold": 0.3, "nms_iou_threshold": 0.02,
                                   "nms_pre_max": 300, "nms_post_max": 30,
                                   "proposals_train": {"pre_max": 900, "post_max": 64, "iou_threshold": 0.75},
                                   "proposals_test": {"pre_max": 200, "post_max": 20, "iou_threshold": 0.6,
                                                      "score_threshold": 0.1}}}}


def test_an_old_style_config_dict_migrates_to_the_postprocess_sections():
    old = _old_style()
    new = migrate_config(old)
    assert old == _old_style()  # not changed in place
    head, roi = new["model"]["head"], new["model"]["roi_head"]
    assert head["postprocess"] == {"score_threshold": 0.2, "iou_threshold": 0.05, "pre_max": 1000, "post_max": 50}
    assert head["post_centre_margin"] == 1.5 and "post_center_margin" not in head
    assert not {"score_threshold", "nms_iou_threshold", "nms_pre_max", "nms_post_max"} & (set(head) | set(roi))
    assert roi["proposals"] == {"pre_max": 200, "post_max": 20, "iou_threshold": 0.6, "score_threshold": 0.1,
                                "train": {"pre_max": 900, "post_max": 64, "iou_threshold": 0.75}}
    cfg = stored_experiment(old)
    assert cfg.model.head.postprocess == PostProcessConfig(0.2, 0.05, 1000, 50)
    assert cfg.model.head.post_centre_margin == 1.5
    assert cfg.model.roi_head.postprocess == PostProcessConfig(0.3, 0.02, 300, 30)
    assert cfg.model.roi_head.proposals.budget(False) == PostProcessConfig(0.1, 0.6, 200, 20)
    assert cfg.model.roi_head.proposals.budget(True) == PostProcessConfig(0.0, 0.75, 900, 64)  # its own score default
    assert migrate_config(new) == new and migrate_config(to_dict(cfg)) == to_dict(cfg)  # today's: as it is
    with pytest.raises(ConfigError, match=r"unknown key 'model\.head\.score_threshold'"):
        from_dict(ExperimentConfig, old)  # without the migration the old keys are unknown


def _in_old_spelling(config: dict) -> dict:
    """``config`` (today's schema) with the keys of ``RENAMED_KEYS`` under their old names, as
    checkpoints stored them before the ``postprocess`` sections: migration 2 backwards."""
    out = copy.deepcopy(config)
    for old, new in reversed(list(RENAMED_KEYS.items())):
        parent = out
        for part in new[:-1]:
            parent = parent.get(part, {})
        if new[-1] not in parent:
            continue
        value = parent.pop(new[-1])
        target = out
        for part in old[:-1]:
            target = target.setdefault(part, {})
        target[old[-1]] = value
    for head in ("head", "roi_head"):
        if out["model"].get(head, {}).get("postprocess") == {}:
            del out["model"][head]["postprocess"]
    return out


def test_a_checkpoint_with_the_old_keys_loads_with_its_values(tmp_path):
    """A checkpoint that stores the old keys (the shipped SECOND + EdgeHead's config written in
    them, its weights) loads with the values they name; its proposals are its own."""
    from cornerpoint3d.engine.inference import load_trained_model

    ckpt = torch.load(ROOT / "checkpoints" / "second-edgehead_sim-waymo.pt", weights_only=True)
    today = migrate_config(ckpt["config"])
    stored = _in_old_spelling(today)
    assert migrate_config(stored) == today and stored != today
    assert {"nms_iou_threshold", "proposals_test", "proposals_train"} <= (set(stored["model"]["head"])
                                                                           | set(stored["model"]["roi_head"]))
    assert "postprocess" not in stored["model"]["head"] and "proposals" not in stored["model"]["roi_head"]
    path = tmp_path / "old_keys.pt"
    torch.save({**ckpt, "config": stored}, path)
    model, cfg = load_trained_model(path, torch.device("cpu"))
    head, roi = stored["model"]["head"], stored["model"]["roi_head"]
    assert cfg.model.head.postprocess == PostProcessConfig(head["score_threshold"], head["nms_iou_threshold"],
                                                           head["nms_pre_max"], head["nms_post_max"])
    assert cfg.model.head.post_centre_margin == head["post_center_margin"]
    assert cfg.model.roi_head.postprocess == PostProcessConfig(roi["score_threshold"], roi["nms_iou_threshold"],
                                                               roi["nms_pre_max"], roi["nms_post_max"])
    assert to_dict(cfg.model.roi_head.proposals.budget(False)) == {**roi["proposals_test"], "per_class": False,
                                                                    "train": None}
    assert to_dict(cfg.model.roi_head.proposals.budget(True)) == {**roi["proposals_train"], "per_class": False,
                                                                   "train": None}
    assert model.roi_head.proposal_budget(False).score_threshold == 0.1  # the test-time score the recipe sets
    assert to_dict(cfg) == to_dict(load_experiment(SECOND_EDGE)) | {"train": to_dict(cfg.train)}


def test_a_user_yaml_in_the_old_keys_is_read_file_by_file(tmp_path):
    """Old keys over a base in today's keys win where they are written, and the other way round."""
    old = tmp_path / "old.yaml"
    old.write_text(yaml.safe_dump({"_base_": str(SECOND_EDGE), "model": {
        "head": {"nms_iou_threshold": 0.3, "post_center_margin": 2.0},
        "roi_head": {"proposals_test": {"post_max": 50}, "nms_post_max": 40}}}))
    cfg = load_experiment(old)
    base = load_experiment(SECOND_EDGE)
    assert cfg.model.head.postprocess == dataclasses.replace(base.model.head.postprocess, iou_threshold=0.3)
    assert cfg.model.head.post_centre_margin == 2.0
    assert cfg.model.roi_head.proposals == dataclasses.replace(base.model.roi_head.proposals, post_max=50)
    assert cfg.model.roi_head.postprocess.post_max == 40 and cfg.model.roi_head.postprocess.iou_threshold == 0.1
    new = tmp_path / "new.yaml"
    new.write_text(yaml.safe_dump({"_base_": "old.yaml", "model": {"head": {"postprocess": {"iou_threshold": 0.4}}}}))
    assert load_experiment(new).model.head.postprocess.iou_threshold == 0.4  # the later file, in today's keys
    sets = [parse_set("model.head.nms_pre_max=77"), parse_set("model.head.postprocess.post_max=33")]
    assert load_experiment(new, sets).model.head.postprocess.pre_max == 77
    assert load_experiment(new, sets).model.head.postprocess.post_max == 33


def test_old_set_keys_at_test_time_are_checked_and_applied_under_todays_names():
    check_test_time_overrides([parse_set("model.head.nms_iou_threshold=0.2"),
                               parse_set("model.roi_head.proposals_test.post_max=10")])
    with pytest.raises(ConfigError, match=r"--set model\.roi_head\.proposals_train\.pre_max: cannot change"):
        check_test_time_overrides([parse_set("model.roi_head.proposals_train.pre_max=10")])
    assert renamed_key(("model", "roi_head", "proposals_train", "pre_max")) == \
        ("model", "roi_head", "proposals", "train", "pre_max")
    stored = to_dict(load_experiment(SECOND_EDGE))
    cfg = stored_experiment(stored, overrides=[parse_set("model.head.score_threshold=0.45")])
    assert cfg.model.head.postprocess.score_threshold == 0.45


@pytest.mark.parametrize("head, field_name, want", [
    ({"type": "anchor", "anchors": [{"name": "Car", "size": [4, 2, 1.5], "bottom": 0}]}, "head",
     PostProcessConfig(0.2, 0.01, 4096, 500)),
    ({"type": "centre_heatmap"}, "head", PostProcessConfig(0.2, 0.7, 4096, 500)),
    ({"type": "corner_heatmap"}, "head", PostProcessConfig(0.2, 0.7, 4096, 500)),
])
def test_a_partial_postprocess_section_keeps_the_heads_defaults(head, field_name, want):
    cfg = from_dict(DetectorConfig, {"head": {**head, "postprocess": {"score_threshold": 0.2}},
                                     "roi_head": {"type": "edgehead", "postprocess": {"score_threshold": 0.2},
                                                  "proposals": {"pre_max": 2000, "train": {"post_max": 256}}}})
    assert getattr(cfg, field_name).postprocess == want
    assert cfg.roi_head.postprocess == PostProcessConfig(0.2, 0.01, 4096, 500)
    assert cfg.roi_head.proposals == PostProcessConfig(0.0, 0.7, 2000, 100, train=PostProcessConfig(0.0, 0.8, 9000, 256))
    plain = to_dict(cfg)  # a stored config rebuilds exactly, a null train included
    plain["roi_head"]["proposals"]["train"] = None
    assert from_dict(DetectorConfig, plain).roi_head.proposals.train is None


def test_every_head_keeps_its_own_post_processing_defaults():
    anchors = [{"name": "Car", "size": [4, 2, 1.5], "bottom": 0}]
    cfg = from_dict(DetectorConfig, {"head": {"type": "anchor", "anchors": anchors}, "roi_head": {"type": "edgehead"}})
    assert cfg.head.postprocess == PostProcessConfig(0.1, 0.01, 4096, 500)
    assert from_dict(DetectorConfig, {"head": {"type": "corner_heatmap"}}).head.postprocess == \
        PostProcessConfig(0.1, 0.7, 4096, 500)
    assert cfg.roi_head.postprocess == PostProcessConfig(0.1, 0.01, 4096, 500)
    assert cfg.roi_head.proposals == PostProcessConfig(0.0, 0.7, 1024, 100, train=PostProcessConfig(0.0, 0.8, 9000, 512))
    with pytest.raises(ConfigError, match=r"'head\.postprocess': iou_threshold must be in \[0, 1\]"):
        from_dict(DetectorConfig, {"head": {"type": "centre_heatmap", "postprocess": {"iou_threshold": 1.5}}})


def _config_classes(cls, seen=None):
    """Every dataclass reachable from ``cls`` through its fields' types."""
    seen = set() if seen is None else seen
    if cls in seen:
        return seen
    seen.add(cls)
    stack = list(typing.get_type_hints(cls).values())
    while stack:
        tp = stack.pop()
        if dataclasses.is_dataclass(tp):
            _config_classes(tp, seen)
        stack.extend(typing.get_args(tp))
    return seen


def test_every_config_key_spells_centre():
    """``centre``, the spelling of most of the code; model names such as ``centerpoint`` are values."""
    from cornerpoint3d.metrics.config import EvalConfig
    from cornerpoint3d.sim.config import DomainConfig
    from cornerpoint3d.study.spec import StudySpec

    classes = set().union(*(_config_classes(c) for c in (ExperimentConfig, DomainConfig, StudySpec, EvalConfig)))
    keys = {f.name for c in classes for f in dataclasses.fields(c)}
    assert "post_centre_margin" in keys
    assert not [k for k in keys if "center" in k]
    assert any("center" in old[-1] for old in RENAMED_KEYS)
    assert rename_old_keys({"model": {"head": {"post_center_margin": 0.5}}}) == \
        {"model": {"head": {"post_centre_margin": 0.5}}}
