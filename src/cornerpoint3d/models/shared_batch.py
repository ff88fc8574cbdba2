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
from typing import Callable, Iterator, Optional, Tuple

import torch
import torch.nn.functional as F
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


def _channel_view(v: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``(C,)`` -> broadcastable against ``x`` ``(N, C, ...)``."""
    return v.reshape([1, -1] + [1] * (x.dim() - 2))


class _SharedBatchNormFunction(torch.autograd.Function):
    """Batch normalisation with the statistics and gradient sums of the whole shared batch.

    Forward: each process takes its rows' mean and variance in one pass (BatchNorm's own kernel),
    shares ``n (mean - s)`` and ``n (var + (mean - s)^2)`` (float64) for a shift ``s`` every
    process holds (the running mean: close to the batch mean once training is under way, so
    the variance does not come from the difference of two large numbers), and normalises in one
    fused pass (``F.batch_norm`` with the whole batch's statistics). Backward: the gradient sums
    over the process's rows in one fused pass (the eval-mode BatchNorm backward), then
    ``dx = g w invstd + x a + c`` with per-channel ``a, c`` from the whole batch's sums."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, shift: torch.Tensor, eps: float,
                reducer: Reducer) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        c = x.shape[1]
        rows = x.numel() // c if c else 0
        shift64 = shift.detach().double()
        if rows:
            # this process's mean and biased variance in one pass (torch.var_mean is several times
            # slower over the rows of an (N, C) tensor): the training-mode kernel's saved statistics
            _, mean_l, invstd_l = torch.native_batch_norm(x.detach(), None, None, None, None, True, 0.0, eps)
            var_l = (invstd_l.double() ** -2 - eps).clamp(min=0.0)
            d = mean_l.double() - shift64
            local = torch.cat([rows * d, rows * (var_l + d * d),
                               torch.tensor([float(rows)], dtype=torch.float64)])
        else:  # no row here (e.g. a process without RoIs): it adds nothing to the sums
            local = torch.zeros(2 * c + 1, dtype=torch.float64)
        total = reducer(local)
        n = total[2 * c]
        d_mean = total[:c] / n.clamp(min=1.0)
        var = (total[c:2 * c] / n.clamp(min=1.0) - d_mean * d_mean).clamp(min=0.0)
        mean = shift64 + d_mean
        mean_x, var_x = mean.to(x.dtype), var.to(x.dtype)
        y = F.batch_norm(x, mean_x, var_x, weight, bias, training=False, eps=eps)
        invstd = torch.rsqrt(var + eps).to(x.dtype)
        ctx.save_for_backward(x, weight, mean_x, var_x, invstd)
        ctx.reducer, ctx.count, ctx.eps = reducer, n, eps
        unbiased_var = (var * (n / max(float(n) - 1.0, 1.0))).detach()
        mean, n = mean.detach(), n.detach().clone()
        ctx.mark_non_differentiable(mean, unbiased_var, n)
        return y, mean, unbiased_var, n

    @staticmethod
    def backward(ctx, grad_y: torch.Tensor, _gm, _gv, _gn):
        x, weight, mean, var, invstd = ctx.saved_tensors
        grad_y = grad_y.contiguous()
        c = grad_y.shape[1]
        if grad_y.numel():
            # eval-mode backward with the whole batch's statistics: sum(g * xhat) and sum(g) over these rows
            _, local_w, local_b = torch.ops.aten.native_batch_norm_backward(
                grad_y, x, weight, mean, var, None, None, False, ctx.eps, [False, True, True])
        else:
            local_w = local_b = grad_y.new_zeros(c)
        total = ctx.reducer(torch.cat([local_b, local_w]).double())
        count = max(float(ctx.count), 1.0)  # no row anywhere: the sums are 0, and so is the gradient
        mean_b = (total[:c] / count).to(grad_y.dtype)
        mean_w = (total[c:] / count).to(grad_y.dtype)
        # dx = (g - mean_b - xhat mean_w) w invstd, xhat = (x - mean) invstd: per channel, g s + x a + k
        # (x a and the mean's share of k nearly cancel when |mean| >> std, but x itself carries that
        # rounding already: float32 x has no more digits of x - mean than this keeps)
        s = weight * invstd
        a = -s * invstd * mean_w
        k = -s * mean_b - a * mean
        grad_x = torch.addcmul(_channel_view(k, x), x, _channel_view(a, x))
        grad_x.addcmul_(grad_y, _channel_view(s, x))
        # parameter gradients stay local: DDP averages them and the loss carries the world size
        return grad_x, local_w, local_b, None, None, None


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
        y, mean, unbiased_var, count = _SharedBatchNormFunction.apply(x, self.weight, self.bias, self.running_mean,
                                                                         self.eps, _reducer)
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
