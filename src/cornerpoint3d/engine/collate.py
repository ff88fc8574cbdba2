"""Voxelized frames -> one :class:`~cornerpoint3d.models.batch.VoxelBatch`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np
import torch

from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.models.batch import VoxelBatch


@dataclass
class VoxelizedSample:
    """One frame after transforms and voxelization (numpy, ready to collate).

    Attributes:
        frame_id: the frame's name.
        voxels: ``(V, T, F)`` float32 zero-padded points per voxel.
        coords: ``(V, 3)`` int32 voxel indices ``(z, y, x)``.
        num_points: ``(V,)`` int32 real points per voxel.
        gt_boxes: ``(M, 7)`` float32 boxes ``(x, y, z, l, w, h, yaw)`` in the model's frame.
        gt_labels: ``(M,)`` int64 indices into the class names.
        sample: the transformed frame, kept only for inference (un-shifting, calib, FOV).
    """

    frame_id: str
    voxels: np.ndarray
    coords: np.ndarray
    num_points: np.ndarray
    gt_boxes: np.ndarray
    gt_labels: np.ndarray
    sample: Optional[FrameSample] = None


@dataclass
class CollatedBatch:
    """The model's batch and, for inference, the frames it came from (same order)."""

    batch: VoxelBatch
    samples: List[Optional[FrameSample]] = field(default_factory=list)


def raster_order(coords: np.ndarray) -> np.ndarray:
    """The permutation that sorts ``(N, 3)`` voxel coordinates ``(z, y, x)`` lexicographically:
    ``np.lexsort((x, y, z))``'s, as a stable sort of one linear key (4x faster for 30k voxels)."""
    if len(coords) == 0:
        return np.zeros(0, dtype=np.int64)
    c = coords.astype(np.int64)
    c = c - c.min(axis=0)  # non-negative, so the key keeps the order
    span = c.max(axis=0) + 1
    return np.argsort((c[:, 0] * span[1] + c[:, 1]) * span[2] + c[:, 2], kind="stable")


def collate_voxel_samples(items: Sequence[VoxelizedSample]) -> CollatedBatch:
    """Concatenate frames; ``coords`` gain the batch index as column 0 -> ``(b, z, y, x)``.

    Each frame's voxels are put in raster order (z, then y, then x) instead of the
    voxelizer's first-appearance order (random where the training pipeline shuffles the
    points): the CPU rulebook then finds each voxel's neighbours by merging sorted rows
    instead of hashing (``models/ops/fused_sparse_conv.py``). The sparse convolutions' outputs do not depend
    on the order (each output voxel sums over the kernel offsets in a fixed order); sums
    over voxels elsewhere (BatchNorm's batch statistics, RoI pooling) only up to rounding.
    """
    if not items:
        raise ValueError("cannot collate an empty batch")
    orders = [raster_order(s.coords) for s in items]
    coords = [np.column_stack([np.full(len(s.coords), b, dtype=np.int32), s.coords[o].astype(np.int32)])
              for b, (s, o) in enumerate(zip(items, orders))]
    batch = VoxelBatch(
        voxels=torch.from_numpy(np.concatenate([s.voxels[o] for s, o in zip(items, orders)]).astype(np.float32,
                                                                                                   copy=False)),
        num_points=torch.from_numpy(np.concatenate([s.num_points[o] for s, o in zip(items, orders)]).astype(
            np.int32, copy=False)),
        coords=torch.from_numpy(np.concatenate(coords).reshape(-1, 4)),
        batch_size=len(items),
        gt_boxes=[torch.from_numpy(np.asarray(s.gt_boxes, dtype=np.float32).reshape(-1, 7)) for s in items],
        gt_labels=[torch.from_numpy(np.asarray(s.gt_labels, dtype=np.int64).reshape(-1)) for s in items],
        frame_ids=[s.frame_id for s in items],
    )
    return CollatedBatch(batch=batch, samples=[s.sample for s in items])
