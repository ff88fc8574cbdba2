"""One post-processing step: score threshold -> top-k -> rotated NMS -> top-k, with separate
training and testing budgets (a RoI stage takes many proposals while training, few at test).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from cornerpoint3d.models.ops.nms import rotated_nms


@dataclass(frozen=True)
class NMSBudget:
    """Attributes:
        pre_max: best-scored boxes entering NMS.
        post_max: boxes leaving it.
        iou_threshold: rotated BEV IoU above which a lower-scored box is suppressed.
    """

    pre_max: int
    post_max: int
    iou_threshold: float

    def __post_init__(self) -> None:
        if self.pre_max < 1 or self.post_max < 1:
            raise ValueError(f"pre_max and post_max must be >= 1, got {self.pre_max}, {self.post_max}")
        if not 0.0 <= self.iou_threshold <= 1.0:
            raise ValueError(f"iou_threshold must be in [0, 1], got {self.iou_threshold}")


@dataclass(frozen=True)
class PostProcess:
    """Select a frame's boxes (OpenPCDet's RoI-head proposal defaults: 9000 -> 512 at 0.8 while
    training, 1024 -> 100 at 0.7 at test).

    Attributes:
        score_threshold: boxes scoring at or below it are dropped first.
        train, test: the budgets of ``training=True`` / ``False``.
        per_class: NMS within each class separately (then the best ``post_max`` over all).
    """

    score_threshold: float = 0.0
    train: NMSBudget = field(default_factory=lambda: NMSBudget(9000, 512, 0.8))
    test: NMSBudget = field(default_factory=lambda: NMSBudget(1024, 100, 0.7))
    per_class: bool = False

    def __call__(self, boxes: torch.Tensor, scores: torch.Tensor, labels: torch.Tensor,
                 training: bool) -> torch.Tensor:
        """Indices ``(K,)`` into ``boxes`` ``(N, 7)`` / ``scores`` ``(N,)`` / ``labels`` ``(N,)`` kept, best first."""
        budget = self.train if training else self.test
        above = torch.nonzero(scores > self.score_threshold, as_tuple=True)[0]
        if not self.per_class:
            return above[rotated_nms(boxes[above], scores[above], budget.iou_threshold, budget.pre_max,
                                     budget.post_max)]
        kept = [own[rotated_nms(boxes[own], scores[own], budget.iou_threshold, budget.pre_max, budget.post_max)]
                for own in (above[labels[above] == c] for c in torch.unique(labels[above]))]
        if not kept:
            return above
        merged = torch.cat(kept)
        return merged[torch.argsort(scores[merged], descending=True)[:budget.post_max]]
