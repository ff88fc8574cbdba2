"""Run a trained detector: checkpoint -> model, frames -> detections in the points frame."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, Iterator, List, Sequence, Tuple, Union

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader

from cornerpoint3d.data.sample import FrameSample
from cornerpoint3d.data.transforms import z_shift_of
from cornerpoint3d.engine.checkpoint import load_checkpoint
from cornerpoint3d.engine.collate import collate_voxel_samples
from cornerpoint3d.config_compose import Override
from cornerpoint3d.engine.config import ExperimentConfig, check_test_time_overrides, stored_experiment
from cornerpoint3d.process_lifetime import worker_dies_with
from cornerpoint3d.engine.samples import FrameSamples
from cornerpoint3d.errors import InputError

if TYPE_CHECKING:
    from cornerpoint3d.models.batch import Detections

PathLike = Union[str, Path]


@dataclass
class FramePrediction:
    """Detections of one frame, shifted back to the frame's own points frame.

    Attributes:
        frame: the transformed frame the model saw (its calib, meta, original labels).
        boxes: ``(K, 7)`` float64 ``(x, y, z, l, w, h, yaw)`` in the dataset's points frame
            (the data-integration z-shift undone).
        scores: ``(K,)`` float64.
        labels: ``(K,)`` int64 indices into the model's class names.
    """

    frame: FrameSample
    boxes: np.ndarray
    scores: np.ndarray
    labels: np.ndarray


def load_trained_model(ckpt_path: PathLike, device: torch.device,
                       overrides: Sequence[Override] = ()) -> Tuple[nn.Module, ExperimentConfig]:
    """The model of a checkpoint (config inside), weights loaded, in eval mode on ``device``.

    ``overrides`` (``test --set``) change the stored config first; only the keys of
    ``engine.config.TEST_TIME_KEYS`` may be changed (a one-line ``ConfigError`` otherwise).
    """
    model, cfg, _ = load_trained_checkpoint(ckpt_path, device, overrides)
    return model, cfg


def load_trained_checkpoint(ckpt_path: PathLike, device: torch.device, overrides: Sequence[Override] = ()
                            ) -> Tuple[nn.Module, ExperimentConfig, Dict[str, Any]]:
    """:func:`load_trained_model`, and the checkpoint as loaded (``engine.checkpoint.load_checkpoint``),
    for a caller that needs more of it (``training_data``) without reading the file again."""
    from cornerpoint3d.models.build import build_detector

    check_test_time_overrides(overrides)
    ckpt = load_checkpoint(ckpt_path)
    cfg = stored_experiment(ckpt["config"], source=f"{ckpt_path} (stored config)", overrides=overrides)
    model = build_detector(cfg.model, cfg.data.class_names, cfg.grid)
    problem = weights_mismatch(model, ckpt["model"])
    if problem:
        raise InputError(f"the checkpoint's weights do not fit its model config: {problem}", ckpt_path)
    model.load_state_dict(ckpt["model"])
    return model.to(device).eval(), cfg, ckpt


def weights_mismatch(model: nn.Module, state: object) -> str:
    """What keeps ``state`` from loading into ``model``, in one line ("" if it fits)."""
    if not isinstance(state, dict):
        return f"'model' is a {type(state).__name__}, not a mapping of weights"
    own = model.state_dict()
    not_tensors = [k for k, v in state.items() if not isinstance(v, torch.Tensor)]
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    shaped = [k for k in own if k in state and k not in not_tensors and state[k].shape != own[k].shape]
    parts = []
    if not_tensors:
        parts.append(f"{len(not_tensors)} not a tensor (first '{not_tensors[0]}')")
    if missing:
        parts.append(f"{len(missing)} missing (first '{missing[0]}')")
    if unexpected:
        parts.append(f"{len(unexpected)} unexpected (first '{unexpected[0]}')")
    if shaped:
        k = shaped[0]
        parts.append(f"{len(shaped)} of another shape (first '{k}': {tuple(state[k].shape)} in the checkpoint, "
                     f"{tuple(own[k].shape)} in the model)")
    return "; ".join(parts)


def _batches(samples: FrameSamples, batch_size: int, num_workers: int) -> DataLoader:
    return DataLoader(samples, batch_size=batch_size, shuffle=False, collate_fn=collate_voxel_samples,
                      num_workers=num_workers, worker_init_fn=worker_dies_with(os.getpid()))


def frame_prediction(frame: FrameSample, det: "Detections") -> FramePrediction:
    """One frame's detections as a :class:`FramePrediction` (the data-integration z-shift undone)."""
    boxes = det.boxes.detach().double().cpu().numpy().reshape(-1, 7).copy()
    boxes[:, 2] -= z_shift_of(frame)
    return FramePrediction(frame=frame, boxes=boxes, scores=det.scores.double().cpu().numpy(),
                           labels=det.labels.cpu().numpy().astype(np.int64))


@torch.no_grad()
def predict_frames(model: nn.Module, samples: FrameSamples, device: torch.device, batch_size: int = 4,
                   num_workers: int = 0) -> Iterator[FramePrediction]:
    """Detections of every frame of ``samples`` (built with ``keep_sample=True``), in order."""
    model.eval()
    for collated in _batches(samples, batch_size, num_workers):
        detections = model.predict(collated.batch.to(device))
        for frame, det in zip(collated.samples, detections):
            yield frame_prediction(frame, det)


@torch.no_grad()
def predict_frames_sharing(models: Sequence[nn.Module], samples: FrameSamples, device: torch.device,
                           batch_size: int = 4, num_workers: int = 0) -> Iterator[List[FramePrediction]]:
    """For every frame of ``samples``, in order, each model's :func:`predict_frames` item; the models
    share a first stage, run once a batch
    (:class:`~cornerpoint3d.models.detectors.shared_first_stage.SharedFirstStage`)."""
    from cornerpoint3d.models.detectors.shared_first_stage import SharedFirstStage

    for model in models:
        model.eval()
    shared = SharedFirstStage(models)
    for collated in _batches(samples, batch_size, num_workers):
        per_model = shared.predict(collated.batch.to(device))
        for k, frame in enumerate(collated.samples):
            yield [frame_prediction(frame, detections[k]) for detections in per_model]
