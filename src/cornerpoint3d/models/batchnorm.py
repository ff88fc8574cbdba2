"""Re-estimate BatchNorm running statistics after training (precise BN).

With OpenPCDet's BN momentum of 0.01 the running statistics trail the weights by a few
hundred iterations; after a short run (a CPU-scale recipe, a test that overfits a few
frames) eval-mode outputs then differ from train-mode ones. Recalibrating replaces the
running mean/variance by their exact average over some training batches, weights unchanged.
"""

from __future__ import annotations

from typing import Callable, Iterable, TypeVar

import torch
from torch import nn

B = TypeVar("B")


@torch.no_grad()
def recalibrate_batchnorm(model: nn.Module, batches: Iterable[B], forward: Callable[[nn.Module, B], object]) -> int:
    """Reset every BatchNorm's running stats and re-estimate them as the average over ``batches``.

    Args:
        model: the network (its train/eval mode is restored afterwards).
        batches: inputs to run (e.g. a few hundred training frames).
        forward: how to run one batch, e.g. ``lambda m, b: m.extract(b)`` for a detector.

    Returns:
        The number of batches used.
    """
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    saved = [(m, m.momentum) for m in norms]
    was_training = model.training
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative moving average: the exact mean over the batches seen
    model.train()
    n = 0
    try:
        for batch in batches:
            forward(model, batch)
            n += 1
    finally:
        for m, momentum in saved:
            m.momentum = momentum
        model.train(was_training)
    return n
