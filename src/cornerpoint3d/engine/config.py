"""The experiment config: one YAML file = data + model + grid + training + evaluation.

Loaded with :func:`load_experiment` (``yaml.safe_load`` through
``config_schema.load_yaml``): an unknown key or a wrong type is a
``ConfigError`` naming the dotted key and the file. The same dataclass, as a
plain dict, is stored in every checkpoint, so ``cornerpoint3d test`` and
``predict`` rebuild the exact model a run trained.

Example (see ``configs/``)::

    data:
      root: data/sim-waymo
      class_names: [Car]
      augmentation: {flip_x: true, flip_y: true, rotation: [-0.785398, 0.785398], scaling: [0.95, 1.05]}
    grid: {point_range: [-75.2, -75.2, -2, 75.2, 75.2, 4], voxel_size: [0.1, 0.1, 0.15]}
    model: {name: cornerpoint3d, vfe: {num_point_features: 3}, msgm: {}}
    train: {epochs: 30, batch_size_per_gpu: 4, optimizer: {lr: 0.003}}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Union

from cornerpoint3d.config_schema import from_dict, load_yaml, to_dict
from cornerpoint3d.engine.sections import (AugmentationConfig, DataConfig, EvalConfig, IntegrationConfig,
                                           OptimizerConfig, TrainConfig)
from cornerpoint3d.models.config import DetectorConfig, GridConfig

__all__ = ["ExperimentConfig", "load_experiment", "experiment_from_dict", "AugmentationConfig", "DataConfig",
           "EvalConfig", "IntegrationConfig", "OptimizerConfig", "TrainConfig"]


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
    grid: GridConfig = field(default_factory=GridConfig)
    model: DetectorConfig = field(default_factory=DetectorConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    description: str = ""

    def __post_init__(self) -> None:
        if self.data.point_features != self.model.vfe.num_point_features:
            raise ValueError(f"data.point_features ({self.data.point_features}) must equal "
                             f"model.vfe.num_point_features ({self.model.vfe.num_point_features})")


def load_experiment(path: Union[str, Path]) -> ExperimentConfig:
    """Read and validate an experiment YAML."""
    return load_yaml(ExperimentConfig, path)


def experiment_from_dict(data: Mapping[str, Any], source: Optional[str] = None) -> ExperimentConfig:
    """Rebuild a config from its plain-dict form (e.g. the one inside a checkpoint)."""
    return from_dict(ExperimentConfig, data, source)


def experiment_to_dict(cfg: ExperimentConfig) -> Dict[str, Any]:
    return to_dict(cfg)
