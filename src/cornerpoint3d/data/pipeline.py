"""A frame source plus transforms: what the engine iterates over.

``build_pipeline(integration, augmentations, rng)`` returns a :class:`Pipeline`,
a callable ``FrameSample -> FrameSample`` running, in order::

    integration.pre_augmentation()   FOV filter (original frame), class map, z-shift
    augmentations                    e.g. ROS or SN, then flip, rotation, scaling (training only)
    ShufflePoints                    if shuffle_points (training only)
    integration.post_augmentation()  range filter, class filter, min points, feature selection

:class:`DetectionDataset` pairs a :class:`FrameSource` with a pipeline, so
``dataset[i]`` is a ready-to-voxelize frame.

Randomness: a pipeline owns a ``numpy.random.Generator`` but a call may pass its
own. For reproducible multi-worker loading, give each frame its own generator,
e.g. ``np.random.default_rng([seed, epoch, index])``
(:meth:`DetectionDataset.get` does exactly this), so the result does not depend
on which worker loads which frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from cornerpoint3d.data.augment import RandomFlip, RandomRotation, RandomScaling
from cornerpoint3d.data.dataset import FrameSource
from cornerpoint3d.data.integration import DataIntegration
from cornerpoint3d.data.object_resize import RandomObjectScaling, StatisticalNormalization
from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.data.transforms import ShufflePoints, Transform


@dataclass
class AugmentationConfig:
    """Training augmentations, YAML-able (``config_schema.from_dict``). Defaults: ST3D's.

    Attributes:
        flip_x / flip_y: random flips across the x / y axis (probability 0.5 each).
        rotation: world rotation range in radians (``[0, 0]`` disables it).
        scaling: world scaling range (``[1, 1]`` disables it).
        ros_range: ROS factor range, or ``None`` for no ROS.
        ros_classes: classes ROS applies to (empty: all).
        sn_delta: SN ``class -> [dl, dw, dh]``; empty for no SN.
        shuffle_points: permute points before voxelization.
    """

    flip_x: bool = True
    flip_y: bool = True
    rotation: Tuple[float, float] = (-0.78539816, 0.78539816)
    scaling: Tuple[float, float] = (0.95, 1.05)
    ros_range: Optional[Tuple[float, float]] = None
    ros_classes: List[str] = field(default_factory=list)
    sn_delta: Dict[str, Tuple[float, float, float]] = field(default_factory=dict)
    shuffle_points: bool = True

    def build(self) -> List[Transform]:
        """The transforms, in ST3D's order: ROS, SN, flip, rotation, scaling."""
        steps: List[Transform] = []
        if self.ros_range is not None:
            steps.append(RandomObjectScaling(tuple(self.ros_range),  # type: ignore[arg-type]
                                             classes=tuple(self.ros_classes) or None))
        if self.sn_delta:
            steps.append(StatisticalNormalization({k: tuple(v) for k, v in self.sn_delta.items()}))
        if self.flip_x or self.flip_y:
            steps.append(RandomFlip(self.flip_x, self.flip_y))
        if tuple(self.rotation) != (0.0, 0.0):
            steps.append(RandomRotation(tuple(self.rotation)))  # type: ignore[arg-type]
        if tuple(self.scaling) != (1.0, 1.0):
            steps.append(RandomScaling(tuple(self.scaling)))  # type: ignore[arg-type]
        return steps


@dataclass
class Pipeline:
    """Transforms applied in order; ``rng`` is used when a call passes none."""

    transforms: List[Transform]
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))

    def __call__(self, sample: FrameSample, rng: Optional[np.random.Generator] = None) -> FrameSample:
        gen = self.rng if rng is None else rng
        for t in self.transforms:
            sample = t(sample, gen)
        return sample


def build_pipeline(integration: DataIntegration, augmentations: Sequence[Transform] = (),
                   rng: Optional[np.random.Generator] = None, shuffle_points: bool = False) -> Pipeline:
    """Integration around the augmentations (see the module doc)."""
    steps: List[Transform] = list(integration.pre_augmentation()) + list(augmentations)
    if shuffle_points:
        steps.append(ShufflePoints())
    steps += integration.post_augmentation()
    return Pipeline(steps, rng if rng is not None else np.random.default_rng(0))


def training_pipeline(integration: DataIntegration, augment: AugmentationConfig,
                      rng: Optional[np.random.Generator] = None) -> Pipeline:
    """``build_pipeline`` with the augmentations of ``augment``."""
    return build_pipeline(integration, augment.build(), rng, shuffle_points=augment.shuffle_points)


def evaluation_pipeline(integration: DataIntegration) -> Pipeline:
    """Integration only: no augmentation, no shuffling (deterministic)."""
    return build_pipeline(integration, (), None, shuffle_points=False)


@dataclass
class DetectionDataset:
    """A frame source seen through a pipeline: ``dataset[i]`` is a transformed frame.

    Attributes:
        source: the reader.
        pipeline: the transforms.
        seed: base seed; frame ``i`` of epoch ``e`` uses ``default_rng([seed, e, i])``.
        epoch: set by the engine at the start of each epoch.
    """

    source: FrameSource
    pipeline: Pipeline
    seed: int = 0
    epoch: int = 0

    def __len__(self) -> int:
        return len(self.source)

    def get(self, index: int, epoch: Optional[int] = None) -> FrameSample:
        e = self.epoch if epoch is None else epoch
        rng = np.random.default_rng([self.seed, e, index])
        return self.pipeline(self.source[index], rng)

    def __getitem__(self, index: int) -> FrameSample:
        return self.get(index)
