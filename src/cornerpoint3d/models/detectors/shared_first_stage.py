"""Several detectors built on one and the same first stage, run with it once a batch.

A two-stage detector's first stage is frozen (:mod:`cornerpoint3d.models.detectors.two_stage`):
inside an EdgeHead checkpoint it is the very one-stage detector it was initialised from. A
study tests that one-stage detector and the EdgeHead built on it on the same frames, so the
first stage's sparse backbone, BEV backbone and dense head (most of an EdgeHead's test time)
would run twice on every frame. :class:`SharedFirstStage` runs them once and lets each
detector decode the same maps: its own dense-head decoding, or its proposals and RoI head. Each
detector's detections are those of its own ``predict`` (the same operations on the same numbers;
the maps are read, never written).

:func:`same_first_stage` says whether detectors may share: the same first-stage class, BEV grid
and weights (every parameter and buffer equal). The modules' settings that hold no weights
(layer sizes, the voxel feature encoder's inputs) are the caller's to compare: the engine
compares the first stages' configs (:mod:`cornerpoint3d.engine.first_stage_sharing`).
"""

from __future__ import annotations

from typing import List, Sequence

import torch
from torch import nn

from cornerpoint3d.models.batch import Detections, VoxelBatch
from cornerpoint3d.models.detectors.single_stage import SingleStageDetector
from cornerpoint3d.models.detectors.two_stage import TwoStageDetector


def first_stage_of(detector: nn.Module) -> SingleStageDetector:
    """The one-stage detector that proposes ``detector``'s boxes: itself, or a two-stage detector's first stage."""
    if isinstance(detector, TwoStageDetector):
        return detector.first_stage
    if isinstance(detector, SingleStageDetector):
        return detector
    raise TypeError(f"not a detector of this package: {type(detector).__name__}")


def same_first_stage(a: nn.Module, b: nn.Module) -> bool:
    """Whether the first stages of detectors ``a`` and ``b`` are of one class, on one BEV grid, with
    equal weights (parameters and buffers: names, dtypes, shapes and values)."""
    fa, fb = first_stage_of(a), first_stage_of(b)
    if type(fa) is not type(fb) or fa.bev_grid != fb.bev_grid or list(fa.class_names) != list(fb.class_names):
        return False
    sa, sb = fa.state_dict(), fb.state_dict()
    return list(sa) == list(sb) and all(
        sa[k].dtype == sb[k].dtype and sa[k].shape == sb[k].shape and torch.equal(sa[k], sb[k]) for k in sa)


class SharedFirstStage:
    """``detectors`` (in eval mode, their first stages the same: :func:`same_first_stage`, else a
    ValueError) run on a batch with their first stage once (see the module doc)."""

    def __init__(self, detectors: Sequence[nn.Module]):
        if not detectors:
            raise ValueError("no detector to run")
        for other in detectors[1:]:
            if not same_first_stage(detectors[0], other):
                raise ValueError("the detectors' first stages differ: they cannot share one")
        self.detectors = list(detectors)
        self.first_stage = first_stage_of(self.detectors[0])

    @torch.no_grad()
    def predict(self, batch: VoxelBatch) -> List[List[Detections]]:
        """``[detector][frame]`` detections of ``batch``: each detector's own ``predict``, the first stage run once."""
        if batch.coords.shape[0] == 0:  # nothing to run: each detector's own empty answer
            return [d.predict(batch) for d in self.detectors]
        features, outputs = self.first_stage.maps(batch)
        return [d.predict_from(features, outputs) for d in self.detectors]
