"""Release checkpoints keep the model and config, drop the training state, and still load."""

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
    assert out["release"] == {"trained_by": "test", "source": "iter_00000010.pt"}
    assert dst.stat().st_size < src.stat().st_size
