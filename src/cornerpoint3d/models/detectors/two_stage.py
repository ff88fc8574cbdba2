"""A two-stage detector: a frozen one-stage detector proposes boxes, a RoI head refines them.

Composed of the parts it is given: ``first_stage`` (a
:class:`~cornerpoint3d.models.detectors.single_stage.SingleStageDetector`, trained before) and
``roi_head`` (:class:`~cornerpoint3d.models.roi_heads.edge_head.EdgeHead`). The RoI head sees the
first stage's sparse backbone stages and its proposals (the dense head's ``proposals`` with the
RoI head's train / test budget), and implements ``proposal_budget(training)``,
``assign_targets(proposals, gt_boxes, gt_labels)``, ``forward(sparse, rois)``,
``loss(outputs, targets)``, ``zero_loss()`` and ``decode(outputs, proposals)``.

The first stage is frozen, as in the released EdgeHead: no gradient and no weight update. Unlike
the released code it also stays in eval mode, so its BatchNorm running statistics do not drift
while the RoI head trains: the first stage inside a two-stage checkpoint is bit-identical to the
one-stage checkpoint it was initialised from, and proposals at test time are the ones that
checkpoint gives (with drifting statistics they would come from a first stage that was never
evaluated). It also makes stage-two training cheap: the first stage runs without autograd.

While the RoI head trains, the first stage may compute in bfloat16 (``first_stage_precision``):
its 2D part (BEV backbone, necks, dense head) under autocast, its sparse convolutions as bfloat16
products summed in float32 where the CPU has AMX tiles
(:func:`~cornerpoint3d.models.ops.fused_sparse_conv.bfloat16_products`; float32 elsewhere). The
proposals are decoded and the sparse features kept in float32, so the RoI head's inputs are the
float32 features and proposals within bfloat16 rounding of the float32 ones (about 0.4 % of a
regressed value: millimetres to a few centimetres). At test time the whole model runs in float32.
"""

from __future__ import annotations

from contextlib import nullcontext
from typing import ContextManager, Dict, List, Optional, Tuple

import torch
from torch import nn

from cornerpoint3d.models.batch import Detections, VoxelBatch
from cornerpoint3d.models.detectors.single_stage import DetectorFeatures, SingleStageDetector, require_ground_truth
from cornerpoint3d.models.ops.fused_sparse_conv import bfloat16_products
from cornerpoint3d.models.shared_batch import batch_count

#: ``first_stage_precision`` values
PRECISIONS = ("float32", "bfloat16", "auto")


def native_bfloat16(device: torch.device) -> bool:
    """Whether ``device`` computes bfloat16 convolutions natively: a CUDA GPU with bfloat16, or a CPU with
    AVX-512 BF16 or AMX (elsewhere oneDNN emulates bfloat16, slower than float32)."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    if device.type != "cpu":
        return False
    cpu = getattr(torch, "cpu", None)
    checks = [getattr(cpu, name, None) for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")]
    return any(check is not None and check() for check in checks)


def first_stage_dtype(precision: str, device: torch.device) -> torch.dtype:
    """The number format of the first stage while the RoI head trains (see the module doc):
    ``float32``, ``bfloat16``, or for ``auto`` bfloat16 where :func:`native_bfloat16`, else float32."""
    if precision not in PRECISIONS:
        raise ValueError(f"first_stage_precision must be one of {', '.join(PRECISIONS)}, not {precision!r}")
    if precision == "bfloat16" or (precision == "auto" and native_bfloat16(device)):
        return torch.bfloat16
    return torch.float32


class TwoStageDetector(nn.Module):
    """Args:
        first_stage: proposes boxes (frozen: ``requires_grad`` off, always in eval mode).
        roi_head: refines them (see the module doc).
        first_stage_precision: ``float32``, ``bfloat16`` or ``auto``: the number format of the first
            stage while the RoI head trains (:func:`first_stage_dtype`; test time is float32).

    Attributes:
        bev_grid, class_names, grid: the first stage's.
    """

    def __init__(self, first_stage: SingleStageDetector, roi_head: nn.Module, first_stage_precision: str = "float32"):
        super().__init__()
        first_stage_dtype(first_stage_precision, torch.device("cpu"))  # an unknown value fails here
        self.first_stage, self.roi_head = first_stage, roi_head
        self.first_stage_precision = first_stage_precision
        self._dtypes: Dict[torch.device, torch.dtype] = {}
        self.first_stage.requires_grad_(False)
        self.first_stage.eval()
        self.bev_grid, self.class_names, self.grid = first_stage.bev_grid, first_stage.class_names, first_stage.grid

    def train(self, mode: bool = True) -> "TwoStageDetector":
        """Set the RoI head's mode; the first stage stays in eval mode (see the module doc)."""
        super().train(mode)
        self.first_stage.eval()
        return self

    def _reduced_precision(self, device: torch.device, training: bool) -> bool:
        """Whether the first stage computes in bfloat16 now (training, and :func:`first_stage_dtype` says so)."""
        if not training:
            return False
        if device not in self._dtypes:
            self._dtypes[device] = first_stage_dtype(self.first_stage_precision, device)
        return self._dtypes[device] == torch.bfloat16

    def _sparse_precision(self, device: torch.device, training: bool) -> ContextManager[None]:
        """bfloat16 products in the sparse convolutions (CPU) while training in bfloat16, else a no-op."""
        if device.type == "cpu" and self._reduced_precision(device, training):
            return bfloat16_products()
        return nullcontext()

    def _bev_precision(self, device: torch.device, training: bool) -> ContextManager[Optional[torch.dtype]]:
        """Autocast to bfloat16 while training in bfloat16 (a no-op at test time and in float32)."""
        if self._reduced_precision(device, training):
            return torch.autocast(device.type, dtype=torch.bfloat16)
        return nullcontext()

    @torch.no_grad()
    def _first_stage_maps(self, batch: VoxelBatch, training: bool) -> Tuple[DetectorFeatures, Dict[str, torch.Tensor]]:
        """The first stage's :meth:`~SingleStageDetector.maps` in the precision of the moment, as float32."""
        first = self.first_stage
        with self._sparse_precision(batch.voxels.device, training):
            sparse = first.sparse_features(batch)
        with self._bev_precision(batch.voxels.device, training):
            bev = first.bev_features(sparse)
            outputs = first.dense_head(bev)
        outputs = {name: value.float() for name, value in outputs.items()}
        return DetectorFeatures(sparse=sparse, bev=bev.float()), outputs

    def _proposals(self, outputs: Dict[str, torch.Tensor], training: bool) -> List[Detections]:
        return self.first_stage.dense_head.proposals(outputs, self.bev_grid, self.roi_head.proposal_budget(training))

    @torch.no_grad()
    def _propose(self, batch: VoxelBatch, training: bool) -> Tuple[DetectorFeatures, List[Detections]]:
        features, outputs = self._first_stage_maps(batch, training)
        return features, self._proposals(outputs, training)

    def losses(self, batch: VoxelBatch) -> Dict[str, torch.Tensor]:
        """The RoI head's losses on RoIs sampled from the first stage's proposals (total under ``"loss"``).

        A frame without a proposal takes its ground-truth boxes as RoIs, so that every frame
        contributes (the head's BatchNorm needs rows). A step whose whole batch (over the
        processes sharing it) still has fewer than two RoIs, e.g. two sim-kitti frames with at
        most one car and nothing proposed, has nothing a BatchNorm can normalise: its loss is
        the head's zero loss."""
        require_ground_truth(batch)
        features, proposals = self._propose(batch, training=True)
        proposals = [p if p.boxes.shape[0] else Detections(g.to(p.boxes), torch.ones(g.shape[0], device=g.device),
                                                          l.to(p.labels))
                     for p, g, l in zip(proposals, batch.gt_boxes, batch.gt_labels)]
        targets = self.roi_head.assign_targets(proposals, batch.gt_boxes, batch.gt_labels)
        if batch_count(sum(r.shape[0] for r in targets.rois)) < 2:
            return self.roi_head.zero_loss()
        return self.roi_head.loss(self.roi_head(features.sparse, targets.rois), targets)

    def forward(self, batch: VoxelBatch):
        """Train mode: the loss dict (total under ``"loss"``). Eval mode: :meth:`predict`."""
        if self.training:
            return self.losses(batch)
        return self.predict(batch)

    @torch.no_grad()
    def predict(self, batch: VoxelBatch) -> List[Detections]:
        """The refined proposals, one :class:`Detections` per frame (no voxel or no proposal: none)."""
        if batch.coords.shape[0] == 0:
            return self.first_stage.predict(batch)
        return self.predict_from(*self._first_stage_maps(batch, training=False))

    @torch.no_grad()
    def predict_from(self, features: DetectorFeatures, outputs: Dict[str, torch.Tensor]) -> List[Detections]:
        """The refined proposals of the first stage's float32 :meth:`~SingleStageDetector.maps` output
        (not changed: other detectors may decode it too)."""
        proposals = self._proposals(outputs, training=False)
        if sum(p.boxes.shape[0] for p in proposals) == 0:
            return proposals
        return self.roi_head.decode(self.roi_head(features.sparse, [p.boxes for p in proposals]), proposals)
