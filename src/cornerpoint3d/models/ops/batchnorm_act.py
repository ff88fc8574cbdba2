"""A frozen BatchNorm, a residual and a ReLU on a sparse convolution's output, in one pass.

Why: a sparse backbone layer ends ``relu(bn(conv(x)) (+ identity))``. In inference (a test, or the
frozen first stage under a RoI head) torch runs that as two or three operations, each reading its
input and writing a fresh ``(N, C)`` tensor: a torch profile of the CPU recipe's frozen sparse
backbone puts them at 6.8 ms a frame, against 25 ms for its 13 convolutions.

What: :func:`batchnorm_act` gives the same floats, bit for bit, from one C++ pass over the
convolution's output in place (``cp3d_batchnorm_act`` in ``sparse_conv_kernels.cpp``), wherever no
gradient is needed: a BatchNorm in eval mode, no autograd, CPU float32. Elsewhere, and where the
kernels are not built, torch's operations run. Bit for bit is checked, not assumed: before its
first use for a channel count the pass is compared with torch on random statistics and inputs
(with and without residual and ReLU); on a mismatch (another torch version rounding otherwise)
torch's operations run for that channel count, and one warning says so.
"""

from __future__ import annotations

import logging
from typing import Dict, Optional

import torch
from torch import nn

from cornerpoint3d.models.ops.fused_sparse_conv import load_kernels

log = logging.getLogger(__name__)

# channel count -> whether the pass equals torch's operations on this machine and torch version
_MATCHES: Dict[int, bool] = {}


def _torch_path(bn: nn.Module, features: torch.Tensor, residual: Optional[torch.Tensor], relu: bool) -> torch.Tensor:
    out = bn(features)
    if residual is not None:
        out = out + residual
    return torch.relu(out) if relu else out


def _pass(lib, bn: nn.modules.batchnorm._BatchNorm, features: torch.Tensor, residual: Optional[torch.Tensor],
          relu: bool) -> torch.Tensor:
    ptr = lambda t: t.data_ptr() if t is not None else None  # noqa: E731
    lib.cp3d_batchnorm_act(features.data_ptr(), features.shape[0], features.shape[1], ptr(bn.weight.detach()),
                           ptr(bn.bias.detach()), ptr(bn.running_mean), ptr(bn.running_var), float(bn.eps),
                           ptr(residual), int(relu))
    return features


def _matches_torch(lib, channels: int) -> bool:
    """Whether the pass equals torch's operations for ``channels`` (checked once per count)."""
    if channels not in _MATCHES:
        gen = torch.Generator().manual_seed(channels)
        bn = nn.BatchNorm1d(channels, eps=1e-3).eval()
        with torch.no_grad():
            bn.weight.copy_(torch.rand(channels, generator=gen) * 3 + 0.1)
            bn.bias.copy_(torch.randn(channels, generator=gen))
            bn.running_mean.copy_(torch.randn(channels, generator=gen))
            bn.running_var.copy_(torch.rand(channels, generator=gen) * 4 + 1e-3)
            x = torch.randn(67, channels, generator=gen) * 5
            x[0, 0], x[1, 0] = -0.0, float("nan")
            identity = torch.randn(67, channels, generator=gen)
            ok = all(torch.equal(_torch_path(bn, x, res, relu).view(torch.int32),
                                 _pass(lib, bn, x.clone(), res, relu).view(torch.int32))
                     for res in (None, identity) for relu in (True, False))
        if not ok:
            log.warning("the one-pass BatchNorm + ReLU differs from torch's for %d channels; torch's runs", channels)
        _MATCHES[channels] = ok
    return _MATCHES[channels]


def _one_pass_fits(bn: nn.Module, features: torch.Tensor, residual: Optional[torch.Tensor]) -> bool:
    """No gradient is needed (a frozen BatchNorm with running statistics, autograd off) and every
    tensor is a contiguous CPU float32 one of the expected shape."""
    frozen = (isinstance(bn, nn.modules.batchnorm._BatchNorm) and not bn.training and bn.track_running_stats
              and bn.affine and bn.running_mean is not None and not torch.is_grad_enabled())
    if not frozen or bn.weight.dtype != torch.float32 or bn.running_var.dtype != torch.float32:
        return False
    tensors = [features] if residual is None else [features, residual]
    return (features.dim() == 2 and features.shape[1] == bn.num_features
            and all(t.shape == features.shape and t.device.type == "cpu" and t.dtype == torch.float32
                    and t.is_contiguous() for t in tensors))


def batchnorm_act(bn: nn.Module, features: torch.Tensor, residual: Optional[torch.Tensor] = None,
                  relu: bool = True) -> torch.Tensor:
    """``relu(bn(features) + residual)`` (residual and ReLU optional), the floats of torch's operations.

    Args:
        bn: a ``BatchNorm1d`` (or :class:`~cornerpoint3d.models.shared_batch.SharedBatchNorm`) over C channels.
        features: ``(N, C)`` a convolution's output. Where the one-pass path runs (see the module doc)
            it is overwritten and returned: pass a tensor nothing else reads.
        residual: ``(N, C)`` added after the BatchNorm, or None.
        relu: apply a ReLU last.

    Returns:
        ``(N, C)`` features.
    """
    if _one_pass_fits(bn, features, residual):
        lib = load_kernels()
        if lib is not None and _matches_torch(lib, features.shape[1]):
            return _pass(lib, bn, features, residual, relu)
    return _torch_path(bn, features, residual, relu)
