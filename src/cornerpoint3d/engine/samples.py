"""Dataset frames -> transformed, voxelized samples (what a DataLoader worker produces).

``FrameSamples`` wraps any indexable dataset of :class:`FrameSample` (the data
layer's ``KittiLayoutDataset``, or a test's list) with a transform pipeline and
a voxelizer. A training key is ``(epoch, index)``: the frame's augmentation
generator is derived from ``(seed, epoch, index)`` only, so the same key gives
the same sample in any worker, on any rank, before or after a resume.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol, Sequence, Tuple, Union

import numpy as np

from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.engine.collate import VoxelizedSample
from cornerpoint3d.engine.data_order import SampleKey, augmentation_rng

#: A data transform: ``(frame, generator) -> frame``; ``generator`` is the sample's own
#: (``engine.data_order.augmentation_rng``), so a transform draws the same values on a rerun.
Transform = Callable[[FrameSample, np.random.Generator], FrameSample]


class VoxelsLike(Protocol):
    voxels: np.ndarray
    coords: np.ndarray
    num_points: np.ndarray


@dataclass(frozen=True)
class Voxelizer:
    """Settings for ``cornerpoint3d.data.voxelize.voxelize``.

    Attributes:
        voxel_size: ``(3,)`` metres (x, y, z).
        point_range: ``(6,)`` ``[xmin, ymin, zmin, xmax, ymax, zmax]`` metres.
        max_points_per_voxel: T.
        max_voxels: V cap.
        num_features: point columns fed to the model (3 = x, y, z only, as the paper does).
    """

    voxel_size: Tuple[float, float, float]
    point_range: Tuple[float, float, float, float, float, float]
    max_points_per_voxel: int
    max_voxels: int
    num_features: int = 3

    def __call__(self, points: np.ndarray) -> VoxelsLike:
        from cornerpoint3d.data.voxelize import voxelize

        pts = np.ascontiguousarray(points[:, :self.num_features], dtype=np.float32)
        return voxelize(pts, self.voxel_size, self.point_range, self.max_points_per_voxel, self.max_voxels)


def class_labels(names: np.ndarray, class_names: Sequence[str]) -> Tuple[np.ndarray, np.ndarray]:
    """``(keep mask (M,), labels (K,) int64)``: objects whose name is a model class, and their index."""
    lookup = {n: i for i, n in enumerate(class_names)}
    keep = np.array([n in lookup for n in names], dtype=bool)
    labels = np.array([lookup[n] for n in names[keep]], dtype=np.int64)
    return keep, labels


class FrameSamples:
    """``samples[(epoch, index)]`` or ``samples[index]`` -> :class:`VoxelizedSample`.

    Args:
        dataset: indexable, ``len()``-able, items are :class:`FrameSample`.
        transform: applied to every frame (integration, then augmentation when training).
        voxelizer: points ``(P, F)`` -> voxels.
        class_names: the model's classes; other objects are dropped.
        seed: the run seed (augmentation generators derive from it).
        keep_sample: keep the transformed frame in the output (for inference).
    """

    def __init__(self, dataset: Sequence[FrameSample], transform: Transform,
                 voxelizer: Callable[[np.ndarray], VoxelsLike], class_names: Sequence[str],
                 seed: int, keep_sample: bool = False):
        self.dataset = dataset
        self.transform = transform
        self.voxelizer = voxelizer
        self.class_names = list(class_names)
        self.seed = seed
        self.keep_sample = keep_sample

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, key: Union[SampleKey, int]) -> VoxelizedSample:
        epoch, index = key if isinstance(key, tuple) else (0, int(key))
        frame = self.transform(self.dataset[index], augmentation_rng(self.seed, epoch, index))
        vox = self.voxelizer(frame.points)
        keep, labels = class_labels(np.asarray(frame.gt_names, dtype=object), self.class_names)
        return VoxelizedSample(
            frame_id=frame.frame_id,
            voxels=vox.voxels, coords=vox.coords, num_points=vox.num_points,
            gt_boxes=np.asarray(frame.gt_boxes, dtype=np.float32).reshape(-1, 7)[keep],
            gt_labels=labels,
            sample=frame if self.keep_sample else None,
        )
