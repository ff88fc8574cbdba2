"""Collating voxelized frames: the raster order of each frame's voxels."""

from __future__ import annotations

import numpy as np
import pytest

from cornerpoint3d.engine.collate import VoxelizedSample, collate_voxel_samples, raster_order


@pytest.mark.parametrize("n, high, low", [(3000, 50, 0), (500, 4, 0), (200, 9, -5), (1, 3, 0), (0, 3, 0)])
def test_raster_order_is_lexsorts_order(n, high, low):
    """With repeats too (small ranges), where the sort's stability decides, and negative coordinates."""
    rng = np.random.default_rng(n)
    coords = rng.integers(low, high, size=(n, 3)).astype(np.int32)
    assert np.array_equal(raster_order(coords), np.lexsort((coords[:, 2], coords[:, 1], coords[:, 0])))


def test_collated_frames_are_in_raster_order_with_their_batch_index():
    rng = np.random.default_rng(0)
    items = []
    for n in (40, 25):
        lin = rng.choice(5 * 30 * 30, n, replace=False)
        coords = np.stack([lin // 900, lin // 30 % 30, lin % 30], 1).astype(np.int32)
        items.append(VoxelizedSample(frame_id=str(n), voxels=rng.normal(size=(n, 5, 4)).astype(np.float32),
                                     coords=coords, num_points=rng.integers(1, 6, n).astype(np.int32),
                                     gt_boxes=np.zeros((0, 7), np.float32), gt_labels=np.zeros(0, np.int64)))
    batch = collate_voxel_samples(items).batch
    coords = batch.coords.numpy()
    assert coords.shape == (65, 4) and (coords[:40, 0] == 0).all() and (coords[40:, 0] == 1).all()
    for b, item in enumerate(items):
        rows = coords[coords[:, 0] == b, 1:]
        key = (rows[:, 0] * 30 + rows[:, 1]) * 30 + rows[:, 2]
        assert (np.diff(key) > 0).all()
        order = np.lexsort((item.coords[:, 2], item.coords[:, 1], item.coords[:, 0]))
        start = 0 if b == 0 else 40
        assert np.array_equal(batch.voxels.numpy()[start:start + len(order)], item.voxels[order])
