"""The data, training and evaluation sections of an experiment config (YAML).

Every field has the OpenPCDet / released-EdgeHead default where one exists (the
configs of Galaxy-ZRX/EdgeHead at commit c2c9bb8: ``tools/cfgs/dataset_configs/da_*.yaml``
and the ``OPTIMIZATION`` of ``tools/cfgs/waymo_kitti_models_edgehead/*.yaml``); the model sections
live in ``cornerpoint3d.models.config`` and the whole experiment in
``engine.config.ExperimentConfig``. Value checks raise ``ValueError`` in
``__post_init__``, which ``config_schema`` reports with the dotted key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Literal, Optional, Tuple

from cornerpoint3d.data.pipeline import AugmentationConfig

@dataclass
class IntegrationConfig:
    """Data integration (ST3D style) applied to source and target alike.

    ``None`` means "what the dataset declares": ``z_shift``, ``fov_only`` and
    ``ego_radius`` (the ego / minimum-range removal, BEV metres) come from the
    dataset's ``domain.json`` (or the real-data ``domain`` preset).
    """

    z_shift: Optional[float] = None
    fov_only: Optional[bool] = None
    class_map: Dict[str, str] = field(default_factory=dict)
    min_points_in_box: int = 0
    ego_radius: Optional[float] = None

    def __post_init__(self) -> None:
        if self.min_points_in_box < 0:
            raise ValueError(f"'min_points_in_box' must be >= 0, got {self.min_points_in_box}")
        if self.ego_radius is not None and not self.ego_radius >= 0:
            raise ValueError(f"'ego_radius' must be >= 0, got {self.ego_radius}")


@dataclass
class DataConfig:
    """Where the source data is and how a frame becomes the model's input.

    ``augmentation`` is the data layer's ``AugmentationConfig`` (ST3D order: ROS, SN,
    flip, rotation, scaling, point shuffle), used for training only.

    ``format`` says how ``root`` is read:

    - ``kitti_layout``: ``training/``, ``ImageSets/<split>.txt`` and a ``domain.json`` for
      simulated or converted data (real KITTI has none: set ``domain: kitti``);
    - ``waymo_processed``: OpenPCDet's ``waymo_processed_data/`` with the info pickle
      ``info_file`` (e.g. ``waymo_infos_train.pkl``), every ``sampled_interval``-th frame;
    - ``nuscenes_devkit``: a nuScenes ``dataroot`` read through ``nuscenes-devkit``
      (``nuscenes_version``; ``split`` is a devkit scene split such as ``train``).

    Formats other than ``kitti_layout`` carry no ``domain.json``: ``domain`` names the preset.
    """

    root: str
    format: Literal["kitti_layout", "waymo_processed", "nuscenes_devkit"] = "kitti_layout"
    domain: Optional[Literal["kitti", "nuscenes", "waymo"]] = None
    info_file: Optional[str] = None
    sampled_interval: int = 1
    nuscenes_version: str = "v1.0-trainval"
    split: str = "train"
    class_names: List[str] = field(default_factory=lambda: ["Car"])
    point_features: int = 3
    max_points_per_voxel: int = 5
    max_voxels_train: int = 80000
    max_voxels_test: int = 90000
    integration: IntegrationConfig = field(default_factory=IntegrationConfig)
    augmentation: AugmentationConfig = field(default_factory=AugmentationConfig)

    def __post_init__(self) -> None:
        if not self.class_names:
            raise ValueError("'class_names' must list at least one class")
        if len(set(self.class_names)) != len(self.class_names):
            raise ValueError(f"'class_names' has duplicates: {self.class_names}")
        if self.point_features < 3:
            raise ValueError(f"'point_features' must be >= 3 (x, y, z), got {self.point_features}")
        if self.format == "waymo_processed" and not self.info_file:
            raise ValueError("format 'waymo_processed' needs 'info_file' (e.g. waymo_infos_train.pkl)")
        if self.format != "kitti_layout" and self.domain is None:
            raise ValueError(f"format '{self.format}' has no domain.json: set 'domain'")
        for name in ("max_points_per_voxel", "max_voxels_train", "max_voxels_test", "sampled_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"'{name}' must be >= 1")


@dataclass
class OptimizerConfig:
    """``adam_onecycle`` (see ``engine.optim``).

    ``fused``: run AdamW's update as torch's fused kernel (``torch.optim.AdamW(fused=True)``)
    instead of its loop of per-parameter operations. The same update, equal to float rounding
    (about 1 ulp a step) rather than bit for bit; on a CPU the step is about 5x faster. Off by
    default, so a recipe trains bit for bit as before the key existed.
    """

    lr: float = 0.003
    weight_decay: float = 0.01
    beta2: float = 0.99
    moms: Tuple[float, float] = (0.95, 0.85)
    pct_start: float = 0.4
    div_factor: float = 10.0
    final_div_factor: float = 1e4
    fused: bool = False

    def __post_init__(self) -> None:
        if self.lr <= 0:
            raise ValueError(f"'lr' must be > 0, got {self.lr}")
        if self.weight_decay < 0:
            raise ValueError(f"'weight_decay' must be >= 0, got {self.weight_decay}")
        if not 0 < self.pct_start < 1:
            raise ValueError(f"'pct_start' must be in (0, 1), got {self.pct_start}")
        if self.div_factor <= 0 or self.final_div_factor <= 0:
            raise ValueError("'div_factor' and 'final_div_factor' must be > 0")
        if not all(0 <= m < 1 for m in (*self.moms, self.beta2)):
            raise ValueError("'moms' and 'beta2' must be in [0, 1)")


@dataclass
class TrainConfig:
    """The training loop. ``iterations`` (if set) overrides ``epochs``."""

    epochs: int = 30
    iterations: Optional[int] = None
    batch_size_per_gpu: int = 4
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    grad_clip_norm: float = 10.0
    amp: bool = True
    checkpoint_every: int = 1000
    keep_checkpoints: int = 3
    log_every: int = 50
    seed: int = 0
    num_workers: int = 4
    tensorboard: bool = True
    find_unused_parameters: bool = False
    sync_batchnorm: bool = False
    init_from: Optional[str] = None

    def __post_init__(self) -> None:
        if self.epochs < 1:
            raise ValueError(f"'epochs' must be >= 1, got {self.epochs}")
        if self.iterations is not None and self.iterations < 1:
            raise ValueError(f"'iterations' must be >= 1, got {self.iterations}")
        for name in ("batch_size_per_gpu", "checkpoint_every", "keep_checkpoints", "log_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"'{name}' must be >= 1, got {getattr(self, name)}")
        if self.grad_clip_norm <= 0:
            raise ValueError(f"'grad_clip_norm' must be > 0, got {self.grad_clip_norm}")
        if self.num_workers < 0:
            raise ValueError(f"'num_workers' must be >= 0, got {self.num_workers}")
        if not 0 <= self.seed < 2**63:  # the data order and the generators take a non-negative seed
            raise ValueError(f"'seed' must be >= 0, got {self.seed}")


@dataclass
class EvalConfig:
    """``cornerpoint3d test`` defaults (the command line can override split and limit)."""

    split: str = "val"
    batch_size: int = 4
    num_workers: int = 2
    cs_definition: Literal["paper", "released"] = "paper"
    alpha: float = 1.0
    fov_filter_predictions: bool = True

    def __post_init__(self) -> None:
        if self.batch_size < 1:
            raise ValueError(f"'batch_size' must be >= 1, got {self.batch_size}")
        if self.alpha <= 0:
            raise ValueError(f"'alpha' must be > 0, got {self.alpha}")
