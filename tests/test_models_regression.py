"""The reshape of ``models/`` (issue 9) changes no behaviour, and old checkpoints still load.

- every config under configs/ builds a model with the same state-dict keys and shapes as
  before (``tests/data/state_dict_shapes.json``, taken before the reshape);
- the shipped checkpoints (CenterPoint's and CornerPoint3D's stored configs use the old head
  schema, ``head.anchor``) reproduce their detections on two real KITTI frames
  (``tests/data/shipped_detections.npz``; bit-identical on one machine, to 1e-4 m across CPUs);
- the migration of a stored config (``engine.config_migration``) on hand-made cases, and a
  resumed run started with the old schema.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from cornerpoint3d.config_schema import to_dict
from cornerpoint3d.engine.config import load_experiment, stored_experiment
from cornerpoint3d.engine.config_migration import migrate_config
from cornerpoint3d.errors import ConfigError
from model_fixtures import CHECKPOINTS, DETECTIONS, OLD_SCHEMA, ROOT, SHAPES, recipes, shipped_detections, state_dict_shapes

#: every config's resolved dict before the head type (the old schema), see test_config_compose.py
RESOLVED = ROOT / "tests" / "data" / "resolved_configs.json"


def test_every_config_keeps_its_state_dict_keys_and_shapes():
    snapshot = json.loads(SHAPES.read_text())
    assert sorted(snapshot) == [str(p.relative_to(ROOT)) for p in recipes()]
    for name, shapes in snapshot.items():
        assert state_dict_shapes(ROOT / name) == shapes, name


@pytest.mark.parametrize("name", sorted(CHECKPOINTS))
def test_shipped_checkpoints_reproduce_their_detections(name):
    """The shipped models' detections on two real KITTI frames, as recorded (tests/model_fixtures.py).

    On one machine they are bit-identical run to run; another CPU's convolution kernels round
    differently (seen here: 1e-6 m on boxes between two machines), so boxes must agree to
    1e-4 m, scores to 1e-5 and labels and counts exactly: a change of model or decoding moves
    them far more."""
    head = torch.load(CHECKPOINTS[name], weights_only=True)["config"]["model"]["head"]
    assert ("anchor" in head) == (name in OLD_SCHEMA)  # the two trained before the head type: the old schema
    before = np.load(DETECTIONS)
    now = shipped_detections(name)
    assert sorted(now) == sorted(k.split("/", 1)[1] for k in before if k.startswith(name + "/"))
    assert len(now["000008/boxes"]) > 0
    for key, value in now.items():
        old = before[f"{name}/{key}"]
        assert value.dtype == old.dtype and value.shape == old.shape, key
        if key.endswith("labels"):
            assert np.array_equal(value, old), key
        else:
            np.testing.assert_allclose(value, old, rtol=0, atol=1e-4 if key.endswith("boxes") else 1e-5, err_msg=key)


def _old_model(name: str, head: dict) -> dict:
    return {"data": {"root": "x", "class_names": ["Car"], "point_features": 3},
            "model": {"name": name, "vfe": {"num_point_features": 3}, "head": head}}


@pytest.mark.parametrize("name, head, expected", [
    ("centerpoint", {"anchor": "center", "top_k": 7}, "centre_heatmap"),
    ("centerpoint", {"anchor": "nearest_corner"}, "corner_heatmap"),  # the paper's ablation
    ("cornerpoint3d", {"anchor": None}, "corner_heatmap"),  # unset: chosen by the name
    ("cornerpoint3d", {}, "corner_heatmap"),
    ("centerpoint", {}, "centre_heatmap"),
])
def test_migration_of_the_old_head_anchor(name, head, expected):
    old = _old_model(name, head)
    new = migrate_config(old)
    assert new["model"]["head"]["type"] == expected and "anchor" not in new["model"]["head"]
    assert old == _old_model(name, head)  # not changed in place
    assert new["model"]["head"].get("top_k") == head.get("top_k")
    cfg = stored_experiment(old)
    assert cfg.model.head.type == expected
    assert cfg.model.head.peak_kernel == (3 if expected == "corner_heatmap" else 1)  # the type's own defaults
    assert migrate_config(new) == new  # today's schema is left as it is


def test_migration_without_a_head_section_and_bad_values():
    old = _old_model("cornerpoint3d", {})
    del old["model"]["head"]
    assert migrate_config(old)["model"]["head"] == {"type": "corner_heatmap"}
    with pytest.raises(ConfigError, match=r"model\.head"):
        stored_experiment(_old_model("centerpoint", {"anchor": "middle"}), source="ckpt.pt")


def test_a_head_without_type_is_an_error_not_the_first_type():
    data = migrate_config(_old_model("centerpoint", {}))
    del data["model"]["head"]["type"]
    data["model"]["head"]["top_k"] = 5
    with pytest.raises(ConfigError, match=r"^cfg\.yaml: 'model\.head' needs a 'type:' .*fit centre_heatmap, "
                                          r"corner_heatmap$"):
        from cornerpoint3d.engine.config import experiment_from_dict

        experiment_from_dict(data, source="cfg.yaml")
    data["model"]["head"]["type"] = "anchor_heatmap"
    with pytest.raises(ConfigError, match=r"'model\.head\.type' must be one of"):
        experiment_from_dict(data, source="cfg.yaml")


def test_a_run_started_with_the_old_schema_resumes(tmp_path):
    """``train`` on a run folder whose checkpoints store the old schema keeps that stored dict
    (so the trainer's resume comparison passes) when it migrates to the same experiment."""
    from cornerpoint3d.engine.checkpoint import CheckpointDirectory
    from cornerpoint3d.engine.api import stored_config
    from cornerpoint3d.engine.trainer import CHECKPOINT_DIR

    old = json.loads(RESOLVED.read_text())["configs/cpu/cornerpoint3d_sim-waymo.yaml"]
    CheckpointDirectory(tmp_path / CHECKPOINT_DIR).save({"model": {}, "config": old, "iteration": 1}, 1)
    plain = to_dict(load_experiment(ROOT / "configs/cpu/cornerpoint3d_sim-waymo.yaml"))
    assert stored_config(plain, tmp_path) == old
    other = to_dict(load_experiment(ROOT / "configs/cpu/centerpoint_sim-waymo.yaml"))
    assert stored_config(other, tmp_path) == other  # another experiment: left for the trainer to refuse


def test_a_yaml_file_in_the_old_schema_is_refused_with_the_new_name(tmp_path):
    """A run's stored ``config.yaml`` from before the head type: one line saying what to write."""
    import yaml

    old = json.loads(RESOLVED.read_text())["configs/cpu/centerpoint_sim-waymo.yaml"]
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(old))
    with pytest.raises(ConfigError, match=r"config\.yaml: 'model\.head\.anchor' is the schema before the head type: "
                                          r"write model\.head\.type: centre_heatmap"):
        load_experiment(path)
    path.write_text(yaml.safe_dump(migrate_config(old)))
    assert to_dict(load_experiment(path)) == to_dict(load_experiment(ROOT / "configs/cpu/centerpoint_sim-waymo.yaml"))
