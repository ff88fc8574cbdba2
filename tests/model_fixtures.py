"""Regression fixtures of the models: state-dict shapes of every config, shipped detections.

Taken before ``models/`` was reshaped (issue 9) and compared by
``tests/test_models_regression.py``: the reshape must not change a single weight name or
shape, nor a single bit of the shipped checkpoints' detections. Regenerate only for a
deliberate change: ``.venv/bin/python tests/model_fixtures.py``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
SHAPES = DATA / "state_dict_shapes.json"
DETECTIONS = DATA / "shipped_detections.npz"
CHECKPOINTS = {name: ROOT / "checkpoints" / f"{name}_sim-waymo.pt"
               for name in ("second", "second-edgehead", "centerpoint", "centerpoint-edgehead", "cornerpoint3d",
                            "cornerpoint3d-edge")}
#: the shipped checkpoints whose stored configs are in the schema before the head type (``head.anchor``)
OLD_SCHEMA = ("centerpoint", "cornerpoint3d")
#: real KITTI frames (N x 4 float32 .bin), read with the KITTI target integration
FRAMES = [ROOT / "tests/data/real/mmdetection3d/demo/data/kitti/000008.bin",
          ROOT / "tests/data/real/kitti_object_vis/data/object/training/velodyne/000001.bin"]


def recipes() -> List[Path]:
    """Every experiment config under configs/: not a base fragment (``_base/``), not a study
    spec (``studies/``)."""
    return sorted(p for p in (ROOT / "configs").rglob("*.yaml") if not {"_base", "studies"} & set(p.parts))


def state_dict_shapes(config: Path) -> Dict[str, List[int]]:
    """``{state_dict key: shape}`` of the detector a config builds."""
    from cornerpoint3d.engine.config import load_experiment
    from cornerpoint3d.models.build import build_detector

    cfg = load_experiment(config)
    model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
    return {k: list(v.shape) for k, v in model.state_dict().items()}


def shipped_detections(name: str, checkpoint=None) -> Dict[str, np.ndarray]:
    """``{"FRAME/boxes|scores|labels": array}`` of a shipped checkpoint (or ``checkpoint``, a
    file of the same model) on :data:`FRAMES` (one thread, CPU)."""
    import torch

    from cornerpoint3d.data.pipeline import evaluation_pipeline
    from cornerpoint3d.data.sample import FrameSample
    from cornerpoint3d.engine.data_setup import target_integration, voxelizer_for
    from cornerpoint3d.engine.inference import load_trained_model, predict_frames
    from cornerpoint3d.engine.samples import FrameSamples

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model, cfg = load_trained_model(checkpoint or CHECKPOINTS[name], torch.device("cpu"))
        out = {}
        for path in FRAMES:
            points = np.fromfile(path, dtype=np.float32).reshape(-1, 4)
            integration = target_integration(cfg.data, cfg.grid, None, "kitti", str(path), fov_only=False)
            frame = FrameSample(frame_id=path.stem, points=points, calib=None, meta={"points_file": str(path)})
            samples = FrameSamples([frame], evaluation_pipeline(integration), voxelizer_for(cfg.data, cfg.grid, False),
                                   cfg.data.class_names, seed=0, keep_sample=True)
            (pred,) = list(predict_frames(model, samples, torch.device("cpu"), batch_size=1))
            for key in ("boxes", "scores", "labels"):
                out[f"{path.stem}/{key}"] = getattr(pred, key)
        return out
    finally:
        torch.set_num_threads(threads)


def main() -> None:
    shapes = {str(p.relative_to(ROOT)): state_dict_shapes(p) for p in recipes()}
    SHAPES.write_text(json.dumps(shapes, indent=1, sort_keys=True) + "\n")
    dets = {f"{name}/{k}": v for name in CHECKPOINTS for k, v in shipped_detections(name).items()}
    np.savez(DETECTIONS, **dets)
    print({k: v.shape for k, v in dets.items()})


if __name__ == "__main__":
    main()
