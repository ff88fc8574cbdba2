"""The experiment config: one YAML file = data + model + grid + training + evaluation.

Loaded with :func:`load_experiment` (``yaml.safe_load`` through
``config_compose.load_composed``; ``_base_`` files and ``--set`` overrides composed as
:mod:`cornerpoint3d.config_compose` says): an unknown key or a wrong type is a
``ConfigError`` naming the dotted key and the file. The same dataclass, as a
plain dict (the resolved config), is stored in every checkpoint, so
``cornerpoint3d test`` and ``predict`` rebuild the exact model a run trained.
``test --set`` may change only the keys in :data:`TEST_TIME_KEYS` of that stored
config (:func:`check_test_time_overrides`): the others shape the weights. Keys of older
schemas are migrated (``engine.config_migration``): in a checkpoint's stored config, in a YAML
file and in a ``--set`` override.

Example (see ``configs/``)::

    data:
      root: data/sim-waymo
      class_names: [Car]
      augmentation: {flip_x: true, flip_y: true, rotation: [-0.785398, 0.785398], scaling: [0.95, 1.05]}
    grid: {point_range: [-75.2, -75.2, -2, 75.2, 75.2, 4], voxel_size: [0.1, 0.1, 0.15]}
    model: {name: cornerpoint3d, vfe: {num_point_features: 3}, msgm: {}, head: {type: corner_heatmap}}
    train: {epochs: 30, batch_size_per_gpu: 4, optimizer: {lr: 0.003}}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence, Union

from cornerpoint3d.config_compose import Override, apply_overrides, load_composed, override_text
from cornerpoint3d.config_schema import absent_optional_section, from_dict, to_dict
from cornerpoint3d.engine.config_migration import migrate_config, rename_old_keys, renamed_key
from cornerpoint3d.engine.sections import (AugmentationConfig, DataConfig, EvalConfig, IntegrationConfig,
                                           OptimizerConfig, TrainConfig)
from cornerpoint3d.errors import ConfigError
from cornerpoint3d.models.config import DetectorConfig, GridConfig

__all__ = ["ExperimentConfig", "load_experiment", "experiment_from_dict", "stored_experiment",
           "AugmentationConfig", "DataConfig", "EvalConfig", "IntegrationConfig", "OptimizerConfig", "TrainConfig"]


@dataclass
class ExperimentConfig:
    """Everything one training run is defined by.

    Attributes:
        data: source dataset, integration settings, augmentations, class names.
        grid: the voxel grid (point range after the z-shift, voxel size).
        model: the detector.
        train: the training loop (epochs/iterations, batch, one-cycle Adam, checkpoints, seed).
        eval: defaults of ``cornerpoint3d test``.
        description: free text, for the reader of the YAML.
    """

    data: DataConfig
    model: DetectorConfig
    grid: GridConfig = field(default_factory=GridConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    description: str = ""

    def __post_init__(self) -> None:
        if self.data.point_features != self.model.vfe.num_point_features:
            raise ValueError(f"data.point_features ({self.data.point_features}) must equal "
                             f"model.vfe.num_point_features ({self.model.vfe.num_point_features})")
        anchors = getattr(self.model.head, "anchors", None)
        if anchors is not None and [a.name for a in anchors] != list(self.data.class_names):
            raise ValueError(f"model.head.anchors name {[a.name for a in anchors]}, but data.class_names are "
                             f"{list(self.data.class_names)} (one anchor class per class, same order)")


#: Keys (and whole sections, for every key below them) that ``cornerpoint3d test --set`` may
#: change in a checkpoint's stored config: evaluation settings and the head's decoding (after
#: the network: peaks, voting, corner decoding, range, post-processing), EdgeHead's test-time
#: proposals and post-processing, and the test voxel cap. Everything else shapes the weights or
#: the training and cannot change under trained weights. (A key in an older spelling is checked
#: under today's name.)
TEST_TIME_KEYS = (
    "eval", "data.max_voxels_test",
    "model.head.top_k", "model.head.peak_kernel", "model.head.vote_radius", "model.head.vote_gate",
    "model.head.yaw_from_vector", "model.head.candidates", "model.head.post_centre_margin",
    "model.head.iou_score_beta",
    "model.head.postprocess", "model.roi_head.postprocess",
    *(f"model.roi_head.proposals.{k}" for k in ("score_threshold", "iou_threshold", "pre_max", "post_max",
                                                "per_class")),
)


def load_experiment(path: Union[str, Path], overrides: Sequence[Override] = ()) -> ExperimentConfig:
    """Read and validate an experiment YAML (bases merged), with ``--set`` ``overrides`` applied.

    Keys renamed since (``config_migration.RENAMED_KEYS``) are read under today's names, file by
    file and override by override. A file from before the head type (e.g. a run's ``config.yaml``
    with ``model.head.anchor``) is refused with a line saying what today's schema calls it."""
    data = load_composed(path, (), rename_old_keys)
    for override in overrides:  # in order: an earlier --set may give a whole section a later one sets into
        parts = renamed_key(tuple(override[0]))
        absent = absent_optional_section(ExperimentConfig, data if isinstance(data, Mapping) else None, parts)
        if absent is not None:
            raise ConfigError(f"--set {override_text(override)}: the config has no {absent} section, and one key "
                              f"would create it with every other key at its default; add the section to the "
                              f"config, or give it whole (--set '{absent}={{...}}')", str(path))
        data = apply_overrides(data, [override], rename_old_keys)
    model = data.get("model") if isinstance(data, Mapping) else None
    head = model.get("head") if isinstance(model, Mapping) else None
    if isinstance(head, Mapping) and "anchor" in head and "type" not in head:
        raise ConfigError("'model.head.anchor' is the schema before the head type: write model.head.type: "
                          "centre_heatmap (anchor center) or corner_heatmap (nearest_corner)", str(path))
    return from_dict(ExperimentConfig, data, str(path))


def experiment_from_dict(data: Mapping[str, Any], source: Optional[str] = None,
                         overrides: Sequence[Override] = ()) -> ExperimentConfig:
    """Rebuild a config from its plain-dict form (e.g. the one inside a checkpoint), with
    ``overrides`` merged in first (``config_compose.apply_overrides``). Keys renamed since
    (``config_migration.rename_old_keys``) are read under today's names, in ``data`` and in
    ``overrides``."""
    return from_dict(ExperimentConfig, apply_overrides(rename_old_keys(data), overrides, rename_old_keys), source)


def stored_experiment(stored: Mapping[str, Any], source: Optional[str] = None,
                      overrides: Sequence[Override] = ()) -> ExperimentConfig:
    """The config a checkpoint stores (any schema, migrated by ``engine.config_migration``), with
    ``overrides`` merged in after the migration."""
    return experiment_from_dict(migrate_config(stored), source, overrides)


def check_test_time_overrides(overrides: Sequence[Override]) -> None:
    """Refuse a ``test --set`` key outside :data:`TEST_TIME_KEYS` (one line naming the key)."""
    for parts, _ in overrides:
        key, today = ".".join(parts), ".".join(renamed_key(tuple(parts)))
        if not any(today == k or today.startswith(k + ".") for k in TEST_TIME_KEYS):
            raise ConfigError(f"--set {key}: cannot change at test time (the checkpoint's weights were trained "
                              f"with the stored value); test may set: {', '.join(TEST_TIME_KEYS)}")


def experiment_to_dict(cfg: ExperimentConfig) -> Dict[str, Any]:
    return to_dict(cfg)
