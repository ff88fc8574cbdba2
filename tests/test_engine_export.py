"""Release checkpoints keep the model and config, drop the training state, and still load."""

import pytest
import torch

from cornerpoint3d.engine.checkpoint import (
    CHECKPOINT_FORMAT, CHECKPOINT_VERSION, export_model_checkpoint, load_checkpoint,
)


def test_export_keeps_weights_and_config(tmp_path):
    src = tmp_path / "iter_00000010.pt"
    weights = {"layer.weight": torch.randn(4, 3), "layer.bias": torch.zeros(4)}
    torch.save({"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "model": weights,
                "optimizer": {"state": {0: {"exp_avg": torch.randn(4, 3)}}}, "config": {"a": 1},
                "iteration": 10, "epoch": 1, "rng": {"torch": torch.get_rng_state()}}, src)
    dst = export_model_checkpoint(src, tmp_path / "release.pt", note={"trained_by": "test"})
    out = load_checkpoint(dst)
    assert set(out) == {"format", "version", "model", "config", "iteration", "epoch", "training_data", "release"}
    assert torch.equal(out["model"]["layer.weight"], weights["layer.weight"])
    assert out["config"] == {"a": 1} and out["iteration"] == 10
    assert out["release"] == {"trained_by": "test", "source": "iter_00000010.pt", "storage": "float32"}
    assert dst.stat().st_size < src.stat().st_size


def test_a_float16_release_is_half_the_size_and_detects_the_same_cars(tmp_path):
    """``--export-storage float16`` on a shipped model: floats stored as float16, loaded back as
    float32, and the confident detections on the real KITTI frames stay where they were."""
    import numpy as np

    from model_fixtures import CHECKPOINTS, shipped_detections

    src = CHECKPOINTS["centerpoint"]
    half = export_model_checkpoint(src, tmp_path / "half.pt", storage="float16")
    stored = load_checkpoint(half)
    assert stored["release"]["storage"] == "float16"
    assert all(v.dtype == torch.float16 for v in stored["model"].values() if v.is_floating_point())
    assert half.stat().st_size < 0.6 * src.stat().st_size
    full, low = shipped_detections("centerpoint"), shipped_detections("centerpoint", half)
    for frame in {k.split("/")[0] for k in full}:
        boxes, scores = full[f"{frame}/boxes"], full[f"{frame}/scores"]
        confident = scores >= 0.3
        assert confident.any()
        for box, score in zip(boxes[confident], scores[confident]):
            d = np.linalg.norm(low[f"{frame}/boxes"][:, :2] - box[:2], axis=1)
            j = int(np.argmin(d))
            assert d[j] < 0.05 and abs(low[f"{frame}/scores"][j] - score) < 0.01, (frame, box, score)
    with pytest.raises(ValueError, match="storage"):
        export_model_checkpoint(src, tmp_path / "bad.pt", storage="int8")


def test_release_storages_halve_all_or_only_the_largest_tensors(monkeypatch):
    from cornerpoint3d.engine import release_storage
    from cornerpoint3d.engine.release_storage import has_large_tensors, stored_weights
    from cornerpoint3d.study.publish import choose_storage

    state = {"fc.weight": torch.randn(64, 40), "conv.weight": torch.randn(8, 4), "steps": torch.tensor(3)}
    monkeypatch.setattr(release_storage, "LARGE_TENSOR_ELEMENTS", 64 * 40)
    assert has_large_tensors(state) and not has_large_tensors({"conv.weight": state["conv.weight"]})
    full, half, large = (stored_weights(state, s) for s in ("float32", "float16", "float16-large"))
    assert {k: v.dtype for k, v in full.items()} == {k: v.dtype for k, v in state.items()}
    assert half["fc.weight"].dtype == half["conv.weight"].dtype == torch.float16 and half["steps"].dtype == torch.int64
    assert large["fc.weight"].dtype == torch.float16 and large["conv.weight"].dtype == torch.float32
    assert torch.equal(large["conv.weight"], state["conv.weight"]) and torch.equal(full["fc.weight"], state["fc.weight"])
    assert large["fc.weight"].data_ptr() != state["fc.weight"].data_ptr()  # copies, never the model's own tensors
    with pytest.raises(ValueError, match="storage"):
        stored_weights(state, "bfloat16")
    # a second stage's first-stage tensors kept as its published first stage keeps them
    two = {"first_stage.conv.weight": state["conv.weight"], "roi_head.fc.weight": state["fc.weight"]}
    kept = stored_weights(two, "float16", first_stage_storage="float32")
    assert kept["first_stage.conv.weight"].dtype == torch.float32 and kept["roi_head.fc.weight"].dtype == torch.float16
    rounded = stored_weights(two, "float16-large", first_stage_storage="float16")
    assert rounded["first_stage.conv.weight"].dtype == rounded["roi_head.fc.weight"].dtype == torch.float16
    with pytest.raises(ValueError, match="storage"):
        stored_weights(two, "float16", first_stage_storage="half")
    # publish keeps the smallest storage within the tolerance, float32 when none is
    assert choose_storage({"float16": 0.05}, 0.1) == "float16"
    assert choose_storage({"float16": 1.67, "float16-large": 0.0}, 0.1) == "float16-large"
    assert choose_storage({"float16": 1.67, "float16-large": 0.2}, 0.1) == "float32"
    assert choose_storage({"float16": 1.67}, 0.1) == "float32"
