"""Detectors that share a first stage run it once (``models.detectors.shared_first_stage``): each
detector's detections stay bit for bit those of its own ``predict``, and detectors whose first
stages differ (another model, or weights rounded to float16) are not grouped."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from cornerpoint3d.data.pipeline import evaluation_pipeline
from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.engine.collate import collate_voxel_samples
from cornerpoint3d.engine.data_setup import target_integration, voxelizer_for
from cornerpoint3d.engine.inference import load_trained_model
from cornerpoint3d.engine.samples import FrameSamples
from cornerpoint3d.models.detectors.shared_first_stage import SharedFirstStage, first_stage_of, same_first_stage

from model_fixtures import FRAMES

ROOT = Path(__file__).resolve().parents[1]
CPU = torch.device("cpu")


def _model(name: str):
    return load_trained_model(ROOT / "checkpoints" / f"{name}.pt", CPU)


def _batch(cfg, frames=FRAMES):
    """The real KITTI frames as one batch for a model of ``cfg``."""
    samples = []
    for path in frames:
        points = np.fromfile(path, dtype=np.float32).reshape(-1, 4)
        integration = target_integration(cfg.data, cfg.grid, None, "kitti", str(path), fov_only=False)
        frame = FrameSample(frame_id=path.stem, points=points, calib=None, meta={"points_file": str(path)})
        samples.append(FrameSamples([frame], evaluation_pipeline(integration), voxelizer_for(cfg.data, cfg.grid, False),
                                    cfg.data.class_names, seed=0, keep_sample=True)[0])
    return collate_voxel_samples(samples).batch


def _same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert torch.equal(x.boxes, y.boxes) and torch.equal(x.scores, y.scores) and torch.equal(x.labels, y.labels)


@pytest.mark.parametrize("first, seconds", [
    ("second_sim-waymo", ("second-edgehead_sim-waymo", "second_w-refine")),
    ("centerpoint_sim-waymo", ("centerpoint-edgehead_sim-waymo",)),
    ("cornerpoint3d_sim-waymo", ("cornerpoint3d-edge_sim-waymo",)),
])
def test_a_shared_first_stage_gives_each_detector_its_own_detections(first, seconds):
    torch.set_num_threads(1)
    models = [_model(n)[0] for n in (first, *seconds)]
    batch = _batch(_model(first)[1])
    alone = [m.predict(batch) for m in models]
    assert sum(len(d.boxes) for d in alone[0]) > 0 and sum(len(d.boxes) for d in alone[1]) > 0
    for order in (models, models[::-1]):  # a detector decoding the maps first changes nothing for the next
        shared = SharedFirstStage(order).predict(batch)
        for model, dets in zip(order, shared):
            _same(dets, alone[models.index(model)])
    assert first_stage_of(models[1]) is models[1].first_stage and first_stage_of(models[0]) is models[0]


def test_first_stages_of_other_weights_are_not_shared():
    second, edge, centerpoint = (_model(n)[0] for n in ("second_sim-waymo", "second-edgehead_sim-waymo",
                                                         "centerpoint_sim-waymo"))
    assert same_first_stage(second, edge) and same_first_stage(edge, second)
    assert not same_first_stage(second, centerpoint)
    # published in float16: its first stage holds second_k's weights rounded, so its maps differ
    assert not same_first_stage(_model("second_k")[0], _model("second_k-edge")[0])
    with pytest.raises(ValueError, match="first stages differ"):
        SharedFirstStage([second, centerpoint])
    with pytest.raises(ValueError, match="no detector"):
        SharedFirstStage([])
    with pytest.raises(TypeError, match="not a detector"):
        first_stage_of(torch.nn.Linear(2, 2))


def test_a_batch_without_voxels_gives_each_detector_no_detection(tmp_path):
    second, cfg = _model("second_sim-waymo")
    edge = _model("second-edgehead_sim-waymo")[0]
    far = tmp_path / "far.bin"
    np.full((10, 4), 500.0, dtype=np.float32).tofile(far)  # every point outside the point range
    batch = _batch(cfg, [far])
    assert batch.coords.shape[0] == 0
    out = SharedFirstStage([second, edge]).predict(batch)
    assert [[len(d.boxes) for d in dets] for dets in out] == [[0], [0]]
