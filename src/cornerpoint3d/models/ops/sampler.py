"""Foreground / background sampling of proposals for a RoI stage (OpenPCDet's ``subsample_rois``).

From each proposal's best IoU with the ground truth: foreground reaches ``fg_threshold``,
background lies below ``bg_threshold`` (in between: neither, never sampled). At most
``round(fg_fraction * num)`` foreground proposals are drawn, background fills the rest of
``num``, and foreground tops it up when background runs short; all without replacement, so
fewer than ``num`` come back when there are not enough. Random draws use ``generator``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch


@dataclass
class SampledRois:
    """Attributes:
        index: ``(K,)`` indices of the sampled proposals, foreground first.
        foreground: ``(K,)`` bool, which of them are foreground.
    """

    index: torch.Tensor
    foreground: torch.Tensor


def _draw(candidates: torch.Tensor, count: int, generator: Optional[torch.Generator]) -> torch.Tensor:
    """``count`` of ``candidates`` ``(M,)`` at random, without replacement."""
    perm = torch.randperm(candidates.numel(), generator=generator, device="cpu").to(candidates.device)
    return candidates[perm[:count]]


def sample_rois(max_iou: torch.Tensor, num: int, fg_fraction: float, fg_threshold: float, bg_threshold: float,
                generator: Optional[torch.Generator] = None, hard_bg_threshold: Optional[float] = None,
                hard_fraction: float = 0.8) -> SampledRois:
    """Sample up to ``num`` of the proposals whose best ground-truth IoUs are ``max_iou`` ``(N,)``.

    With ``hard_bg_threshold``, ``round(hard_fraction * background count)`` of the background
    come from the hard part (IoU at or above ``hard_bg_threshold``) and the rest from the easy
    part, each topping up the other when it runs short (OpenPCDet's hard / easy split).
    """
    if not 0.0 <= fg_fraction <= 1.0 or bg_threshold > fg_threshold:
        raise ValueError(f"need 0 <= fg_fraction ({fg_fraction}) <= 1 and bg_threshold ({bg_threshold}) "
                         f"<= fg_threshold ({fg_threshold})")
    fg = torch.nonzero(max_iou >= fg_threshold, as_tuple=True)[0]
    bg = torch.nonzero(max_iou < bg_threshold, as_tuple=True)[0]
    n_fg = min(int(round(fg_fraction * num)), fg.numel())
    n_bg = min(num - n_fg, bg.numel())
    n_fg = min(num - n_bg, fg.numel())  # foreground tops up a short background
    if hard_bg_threshold is None:
        background = _draw(bg, n_bg, generator)
    else:
        hard, easy = bg[max_iou[bg] >= hard_bg_threshold], bg[max_iou[bg] < hard_bg_threshold]
        n_hard = min(int(round(hard_fraction * n_bg)), hard.numel())
        n_easy = min(n_bg - n_hard, easy.numel())
        n_hard = n_bg - n_easy  # hard tops up a short easy part
        background = torch.cat([_draw(hard, n_hard, generator), _draw(easy, n_easy, generator)])
    index = torch.cat([_draw(fg, n_fg, generator), background])
    foreground = torch.arange(index.numel(), device=max_iou.device) < n_fg
    return SampledRois(index=index, foreground=foreground)
