"""The one post-processing path of every head: which decoded boxes a frame keeps.

:func:`select`: [centre range filter] -> score threshold -> the ``pre_max`` best -> greedy
rotated BEV NMS -> the ``post_max`` best, configured by a
:class:`~cornerpoint3d.models.config.PostProcessConfig` (with separate training and testing
budgets where a head has them: a RoI stage takes many proposals while training, few at test).
The anchor head, both heatmap heads (centre and corner), their proposals for a RoI stage, and
EdgeHead's refined boxes all go through it.
"""

from __future__ import annotations

from typing import Optional

import torch

from cornerpoint3d.models.config import PostProcessConfig
from cornerpoint3d.models.ops.nms import rotated_nms


def in_range(boxes: torch.Tensor, centre_range: torch.Tensor) -> torch.Tensor:
    """``(N,)`` bool: the centre of each of ``boxes`` ``(N, 7)`` lies in ``centre_range`` ``(6,)``
    ``(xmin, ymin, zmin, xmax, ymax, zmax)`` (closed; the boxes' frame)."""
    return ((boxes[:, :3] >= centre_range[:3]) & (boxes[:, :3] <= centre_range[3:])).all(dim=1)


def select(boxes: torch.Tensor, scores: torch.Tensor, labels: torch.Tensor, cfg: PostProcessConfig,
           training: bool = False, centre_range: Optional[torch.Tensor] = None) -> torch.Tensor:
    """Indices ``(K,)`` into the frame's ``boxes`` ``(N, 7)`` / ``scores`` ``(N,)`` / ``labels`` ``(N,)``
    that are kept, best first.

    Args:
        cfg: the budget; ``cfg.budget(training)`` is the one used.
        training: use ``cfg.train`` (where set).
        centre_range: ``(6,)``; when given, boxes whose centre lies outside it are dropped first.
    """
    budget = cfg.budget(training)
    keep = scores > budget.score_threshold
    if centre_range is not None:
        keep &= in_range(boxes, centre_range)
    above = torch.nonzero(keep, as_tuple=True)[0]
    if not budget.per_class:
        return above[rotated_nms(boxes[above], scores[above], budget.iou_threshold, budget.pre_max,
                                 budget.post_max)]
    kept = [own[rotated_nms(boxes[own], scores[own], budget.iou_threshold, budget.pre_max, budget.post_max)]
            for own in (above[labels[above] == c] for c in torch.unique(labels[above]))]
    if not kept:
        return above
    merged = torch.cat(kept)
    return merged[torch.argsort(scores[merged], descending=True)[:budget.post_max]]
