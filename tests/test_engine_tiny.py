"""A tiny detector-shaped model and a tiny synthetic dataset for the engine tests.

The model honours the detector contract (``model(batch)`` -> dict of losses with
``"loss"``; ``model.predict(batch)`` -> ``Detections``) with a mean VFE,
BatchNorm and Dropout, so the engine's handling of BN statistics and of the
torch RNG is exercised. It is test code only, never shipped in ``src``.
"""

from __future__ import annotations

from typing import Dict, List

import numpy as np
import torch
from torch import nn

from cornerpoint3d.data.integration import DataIntegration
from cornerpoint3d.data.pipeline import AugmentationConfig, training_pipeline
from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.engine.collate import collate_voxel_samples
from cornerpoint3d.engine.data_order import DataOrder
from cornerpoint3d.engine.samples import FrameSamples, Voxelizer
from cornerpoint3d.engine.sections import OptimizerConfig, TrainConfig
from cornerpoint3d.engine.trainer import TrainingJob, seed_everything
from cornerpoint3d.models.batch import Detections, VoxelBatch

POINT_RANGE = (-8.0, -8.0, -2.0, 8.0, 8.0, 2.0)
VOXEL = (0.5, 0.5, 0.5)


class TinyDetector(nn.Module):
    """Predicts one box per frame from the mean voxel feature (enough to learn something)."""

    def __init__(self, num_features: int = 3):
        super().__init__()
        self.encode = nn.Sequential(nn.Linear(num_features, 16), nn.BatchNorm1d(16), nn.ReLU(), nn.Dropout(0.2))
        self.box = nn.Linear(16, 7)

    def _frame_features(self, batch: VoxelBatch) -> torch.Tensor:
        mean = batch.voxels.sum(1) / batch.num_points.clamp(min=1).unsqueeze(1).to(batch.voxels.dtype)
        feats = self.encode(mean)
        b = batch.coords[:, 0].long()
        pooled = torch.zeros(batch.batch_size, feats.shape[1], dtype=feats.dtype, device=feats.device)
        pooled.index_add_(0, b, feats)
        counts = torch.bincount(b, minlength=batch.batch_size).clamp(min=1).unsqueeze(1)
        return pooled / counts

    def forward(self, batch: VoxelBatch) -> Dict[str, torch.Tensor]:
        pred = self.box(self._frame_features(batch))
        target = torch.stack([g[0] if len(g) else torch.zeros(7, device=pred.device) for g in batch.gt_boxes])
        loss_box = nn.functional.smooth_l1_loss(pred, target.to(pred.dtype))
        return {"loss": loss_box, "loss_box": loss_box.detach()}

    @torch.no_grad()
    def predict(self, batch: VoxelBatch) -> List[Detections]:
        pred = self.box(self._frame_features(batch))
        pred[:, 3:6] = pred[:, 3:6].abs() + 0.1
        return [Detections(pred[i:i + 1].float(), torch.full((1,), 0.5), torch.zeros(1, dtype=torch.long))
                for i in range(batch.batch_size)]


def synthetic_frames(n: int, seed: int = 0) -> List[FrameSample]:
    """``n`` frames: uniform clutter plus one or two boxes filled with points."""
    rng = np.random.default_rng(seed)
    frames = []
    for i in range(n):
        clutter = rng.uniform([-8, -8, -1.5, 0], [8, 8, 1.5, 1], size=(200, 4))
        boxes, names, parts = [], [], [clutter]
        for _ in range(int(rng.integers(1, 3))):
            box = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), 0.0, 4.0, 1.8, 1.5, rng.uniform(-3, 3)])
            local = rng.uniform(-0.5, 0.5, size=(60, 3)) * box[3:6]
            c, s = np.cos(box[6]), np.sin(box[6])
            xy = local[:, :2] @ np.array([[c, s], [-s, c]]) + box[:2]
            parts.append(np.column_stack([xy, local[:, 2] + box[2], rng.uniform(0, 1, 60)]))
            boxes.append(box)
            names.append("Car")
        frames.append(FrameSample(frame_id=f"{i:06d}", points=np.concatenate(parts).astype(np.float32),
                                  gt_boxes=np.array(boxes), gt_names=np.array(names, dtype=object)))
    return frames


def tiny_samples(n: int = 10, seed: int = 0) -> FrameSamples:
    integration = DataIntegration(point_range=POINT_RANGE, z_shift=0.0, class_names=["Car"], point_features=3)
    augment = AugmentationConfig(flip_x=True, flip_y=True, rotation=(-0.5, 0.5), scaling=(0.95, 1.05))
    voxelizer = Voxelizer(VOXEL, POINT_RANGE, max_points_per_voxel=4, max_voxels=400, num_features=3)
    return FrameSamples(synthetic_frames(n), training_pipeline(integration, augment), voxelizer, ["Car"], seed)


def tiny_job(iterations: int = 12, checkpoint_every: int = 3, seed: int = 7, batch: int = 2,
             n_frames: int = 10, num_workers: int = 0) -> TrainingJob:
    train = TrainConfig(iterations=iterations, batch_size_per_gpu=batch, checkpoint_every=checkpoint_every,
                        keep_checkpoints=2, log_every=2, seed=seed, num_workers=num_workers, tensorboard=True,
                        optimizer=OptimizerConfig(lr=0.01))
    seed_everything(seed)
    model = TinyDetector()
    config = {"tiny": True, "train": {"iterations": iterations, "seed": seed, "batch": batch}}
    return TrainingJob(model=model, samples=tiny_samples(n_frames, seed), train=train, config=config)


# ---------------------------------------------------------------- tests of the helpers' plumbing
def test_samples_are_a_function_of_epoch_and_index():
    samples = tiny_samples(4)
    a, b = samples[(3, 1)], samples[(3, 1)]
    assert np.array_equal(a.voxels, b.voxels) and np.array_equal(a.gt_boxes, b.gt_boxes)
    c = samples[(4, 1)]
    assert not np.array_equal(a.gt_boxes, c.gt_boxes)  # another epoch, another augmentation


def test_collate_builds_a_voxel_batch_with_batch_index():
    samples = tiny_samples(3)
    items = [samples[(0, i)] for i in range(3)]
    batch = collate_voxel_samples(items).batch
    assert batch.batch_size == 3
    assert batch.coords.shape[1] == 4 and batch.coords.dtype == torch.int32
    assert batch.coords[:, 0].tolist() == sum(([b] * len(it.coords) for b, it in enumerate(items)), [])
    assert batch.voxels.shape[0] == sum(len(it.coords) for it in items)
    assert [len(g) for g in batch.gt_boxes] == [len(it.gt_boxes) for it in items]
    assert all(l.dtype == torch.int64 for l in batch.gt_labels)


def test_data_order_shards_cover_the_epoch_and_are_seeded():
    ranks = [DataOrder(11, 2, seed=3, world_size=2, rank=r) for r in range(2)]
    idx = [o.epoch_indices(5) for o in ranks]
    assert len(idx[0]) == len(idx[1]) == 6
    assert set(np.concatenate(idx)) == set(range(11))  # every frame, one padded repeat
    assert ranks[0].batches_per_epoch == 3
    again = DataOrder(11, 2, seed=3, world_size=2, rank=0)
    assert np.array_equal(again.epoch_indices(5), idx[0])
    assert not np.array_equal(ranks[0].epoch_indices(6), idx[0])
    assert ranks[0].batch_keys(5, start_batch=2) == ranks[0].batch_keys(5)[2:]
    assert ranks[0].position(7) == (2, 1)

