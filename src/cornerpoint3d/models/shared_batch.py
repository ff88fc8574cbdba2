"""One training batch split over several processes, with the statistics of the whole batch.

When ``cornerpoint3d train`` uses the cores of one CPU through several processes, each
process takes a part of the recipe's batch (two processes, batch 2: one frame each). Plain
data parallelism would then change the recipe: every BatchNorm would normalise over one
frame instead of two, and the losses would divide by one frame's number of objects. Inside
:func:`shared_batch` both use the sums over all processes instead:

- :class:`SharedBatchNorm` (drop-in for ``BatchNorm1d/2d``, same parameters and buffers)
  normalises with the mean and variance of the whole batch, and its backward pass uses the
  whole batch's gradient sums (as ``torch.nn.SyncBatchNorm``, which has no CPU path);
- :func:`batch_total` gives the loss normalisers (positives, regression targets) summed over
  the processes.

Each process then computes its share ``L_r = (local sum) / (global count)`` of the batch's
loss ``L = sum_r L_r``; the trainer back-propagates ``world_size * L_r`` and DDP averages the
gradients, which gives exactly the gradient of ``L`` (up to float rounding order). Outside
:func:`shared_batch` (one process, evaluation) nothing changes: :class:`SharedBatchNorm` is
then ``F.batch_norm`` and :func:`batch_total` is the identity.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Callable, Iterator, List, Optional, Tuple

import torch
from torch import nn

#: Sums a tensor over the processes sharing the batch (returns a new tensor, same shape).
Reducer = Callable[[torch.Tensor], torch.Tensor]

_reducer: Optional[Reducer] = None


@contextmanager
def shared_batch(reducer: Optional[Reducer]) -> Iterator[None]:
    """Within the block, batch statistics are summed over the processes with ``reducer``
    (``None``: this process holds the whole batch)."""
    global _reducer
    saved, _reducer = _reducer, reducer
    try:
        yield
    finally:
        _reducer = saved


def batch_total(value: torch.Tensor) -> torch.Tensor:
    """``value`` summed over the processes sharing the batch (itself when there is one)."""
    return value if _reducer is None else _reducer(value)


def batch_count(count: int) -> float:
    """A number of items (e.g. regression targets) summed over the processes sharing the batch."""
    if _reducer is None:
        return float(count)
    return float(_reducer(torch.tensor([float(count)], dtype=torch.float64))[0])


def _reduce_dims(x: torch.Tensor) -> List[int]:
    return [0] + list(range(2, x.dim()))


def _channel_view(v: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``(C,)`` -> broadcastable against ``x`` ``(N, C, ...)``."""
    return v.reshape([1, -1] + [1] * (x.dim() - 2))


class _SharedBatchNormFunction(torch.autograd.Function):
    """Batch normalisation with the statistics and gradient sums of the whole shared batch."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, eps: float,
                reducer: Reducer) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        dims = _reduce_dims(x)
        x64 = x.detach().double()
        local = torch.cat([x64.sum(dims), (x64 * x64).sum(dims),
                           torch.tensor([x.numel() / x.shape[1]], dtype=torch.float64)])
        total = reducer(local)
        c = x.shape[1]
        n = total[2 * c]
        mean = total[:c] / n
        var = (total[c:2 * c] / n - mean * mean).clamp(min=0.0)
        invstd = torch.rsqrt(var + eps)
        xhat = (x - _channel_view(mean.to(x.dtype), x)) * _channel_view(invstd.to(x.dtype), x)
        ctx.save_for_backward(xhat, weight, invstd.to(x.dtype))
        ctx.reducer, ctx.count = reducer, n
        mean, unbiased_var = mean.detach(), (var * (n / max(float(n) - 1.0, 1.0))).detach()
        n = n.detach().clone()
        ctx.mark_non_differentiable(mean, unbiased_var, n)
        y = xhat * _channel_view(weight, x) + _channel_view(bias, x)
        return y, mean, unbiased_var, n

    @staticmethod
    def backward(ctx, grad_y: torch.Tensor, _gm, _gv, _gn):
        xhat, weight, invstd = ctx.saved_tensors
        dims = _reduce_dims(grad_y)
        local_b = grad_y.sum(dims)
        local_w = (grad_y * xhat).sum(dims)
        total = ctx.reducer(torch.cat([local_b, local_w]).double())
        c = grad_y.shape[1]
        count = max(float(ctx.count), 1.0)  # no row anywhere: the sums are 0, and so is the gradient
        mean_b = (total[:c] / count).to(grad_y.dtype)
        mean_w = (total[c:] / count).to(grad_y.dtype)
        grad_x = (grad_y - _channel_view(mean_b, grad_y) - xhat * _channel_view(mean_w, grad_y)) \
            * _channel_view(weight * invstd, grad_y)
        # parameter gradients stay local: DDP averages them and the loss carries the world size
        return grad_x, local_w, local_b, None, None


class SharedBatchNorm(nn.modules.batchnorm._BatchNorm):
    """``BatchNorm1d``/``BatchNorm2d`` that, inside :func:`shared_batch` and in training mode,
    normalises over the batch of all processes (see the module doc). Same state dict as the
    module it replaces."""

    def _check_input_dim(self, input: torch.Tensor) -> None:
        if input.dim() < 2:
            raise ValueError(f"expected at least 2D input (N, C, ...), got {input.dim()}D")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if _reducer is None or not self.training or not self.affine or not self.track_running_stats:
            return super().forward(x)
        self._check_input_dim(x)
        y, mean, unbiased_var, count = _SharedBatchNormFunction.apply(x, self.weight, self.bias, self.eps, _reducer)
        if float(count) == 0.0:  # no row in the whole batch (e.g. no RoI): no statistics to track
            return y
        with torch.no_grad():
            self.num_batches_tracked.add_(1)
            factor = 1.0 / float(self.num_batches_tracked) if self.momentum is None else self.momentum
            self.running_mean.mul_(1 - factor).add_(mean.to(self.running_mean.dtype), alpha=factor)
            self.running_var.mul_(1 - factor).add_(unbiased_var.to(self.running_var.dtype), alpha=factor)
        return y


def convert_to_shared_batchnorm(module: nn.Module) -> nn.Module:
    """Replace every ``BatchNorm1d/2d`` in ``module`` by a :class:`SharedBatchNorm` with the same
    parameters and buffers (in place; returns the module, or the replacement at the top)."""
    if isinstance(module, (nn.BatchNorm1d, nn.BatchNorm2d)):
        shared = SharedBatchNorm(module.num_features, module.eps, module.momentum, module.affine,
                                 module.track_running_stats)
        shared.load_state_dict(module.state_dict())
        shared.train(module.training)
        if module.affine:  # a frozen BatchNorm (a two-stage model's first stage) stays frozen
            shared.weight.requires_grad_(module.weight.requires_grad)
            shared.bias.requires_grad_(module.bias.requires_grad)
        return shared
    for name, child in module.named_children():
        replaced = convert_to_shared_batchnorm(child)
        if replaced is not child:
            setattr(module, name, replaced)
    return module
