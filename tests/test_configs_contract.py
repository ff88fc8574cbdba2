"""One contract over every config under configs/: it builds, runs forward / backward / predict on a
tiny synthetic batch, and round-trips a checkpoint (the weights and the stored config rebuild a
model that predicts the same).

Paper-scale configs run on a +-9.6 m point range (same voxels, so the same layers and weights;
only the BEV maps are smaller) so that the test stays cheap on a CPU.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from cornerpoint3d.config_compose import apply_overrides, parse_set
from cornerpoint3d.config_schema import to_dict
from cornerpoint3d.data.voxelize import batch_coords, voxelize
from cornerpoint3d.engine.checkpoint import CheckpointDirectory
from cornerpoint3d.engine.config import experiment_from_dict, load_experiment
from cornerpoint3d.engine.inference import load_trained_model
from cornerpoint3d.models.batch import VoxelBatch
from cornerpoint3d.models.build import build_detector

from model_fixtures import recipes

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = recipes()
SMALL_RANGE = 9.6


def small(path: Path):
    """The config of ``path``, on a small range if it is paper scale, decoding every box."""
    cfg = load_experiment(path)
    plain = to_dict(cfg)
    sets = [parse_set("model.head.postprocess.score_threshold=0.0")]
    if cfg.model.roi_head is not None:  # an untrained RoI stage: keep every proposal and every box
        sets += [parse_set(f"model.roi_head.{k}=0.0") for k in ("postprocess.score_threshold",
                                                                "proposals.score_threshold",
                                                                "proposals.train.score_threshold")]
    if cfg.grid.point_range[3] > 40:
        pr = cfg.grid.point_range
        sets.append(parse_set(f"grid.point_range=[{-SMALL_RANGE}, {-SMALL_RANGE}, {pr[2]}, {SMALL_RANGE}, "
                              f"{SMALL_RANGE}, {pr[5]}]"))
    return experiment_from_dict(apply_overrides(plain, sets))


def tiny_batch(cfg, rng: np.random.Generator) -> VoxelBatch:
    """Two frames: a ground plane and two box-shaped clusters each, inside the config's range."""
    pr = cfg.grid.point_range
    frames, boxes = [], []
    for _ in range(2):
        b = np.array([[rng.uniform(-6, -2), rng.uniform(-6, 6), 0.8, 4.2, 1.8, 1.6, rng.uniform(-math.pi, math.pi)],
                      [rng.uniform(2, 6), rng.uniform(-6, 6), 0.8, 4.0, 1.7, 1.5, rng.uniform(-math.pi, math.pi)]])
        ground = np.column_stack([rng.uniform(-9, 9, 1500), rng.uniform(-9, 9, 1500), np.full(1500, pr[2] + 1.95)])
        blobs = [c[:3] + rng.uniform(-1, 1, (300, 3)) * [c[3] / 2, c[4] / 2, c[5] / 2] for c in b]
        pts = np.concatenate([ground, *blobs])[:, :cfg.data.point_features].astype(np.float32)
        frames.append(voxelize(pts, cfg.grid.voxel_size, cfg.grid.point_range, cfg.data.max_points_per_voxel, 20000))
        boxes.append(torch.from_numpy(b).float())
    v, n, c = batch_coords(frames)
    return VoxelBatch(torch.from_numpy(v), torch.from_numpy(n), torch.from_numpy(c), 2, boxes,
                      [torch.zeros(2, dtype=torch.int64)] * 2)


@pytest.mark.slow
@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: str(p.relative_to(ROOT / "configs")))
def test_every_config_builds_trains_predicts_and_round_trips_a_checkpoint(path, tmp_path):
    torch.manual_seed(0)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        cfg = small(path)
        model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
        batch = tiny_batch(cfg, np.random.default_rng(0))
        model.train()
        losses = model(batch)
        assert torch.isfinite(losses["loss"])
        losses["loss"].backward()
        # every weight that trains gets a gradient (a two-stage model's first stage is frozen)
        assert not [n for n, p in model.named_parameters() if p.requires_grad and p.grad is None]
        assert any(p.requires_grad for p in model.parameters())
        model.eval()
        dets = model.predict(batch)
        assert len(dets) == 2 and sum(len(d.boxes) for d in dets) > 0
        saved = CheckpointDirectory(tmp_path / "ckpt").save({"model": model.state_dict(), "config": to_dict(cfg),
                                                             "iteration": 1}, 1)
        again, again_cfg = load_trained_model(saved, torch.device("cpu"))
        assert to_dict(again_cfg) == to_dict(cfg)
        for a, b in zip(dets, again.predict(batch)):
            assert torch.equal(a.boxes, b.boxes) and torch.equal(a.scores, b.scores) and torch.equal(a.labels, b.labels)
    finally:
        torch.set_num_threads(threads)
