"""Adam with decoupled weight decay and a one-cycle schedule (OpenPCDet's ``adam_onecycle``).

The behaviour follows the published description of ``adam_onecycle``:

- Adam with betas ``(beta1, 0.99)``, eps 1e-8, and *decoupled* weight decay:
  every step multiplies each parameter by ``1 - lr * wd`` before the Adam update,
  BatchNorm parameters included. ``torch.optim.AdamW`` does exactly this, so it
  is the optimiser; the schedule below drives its ``lr`` and ``beta1``.
- One cycle per *iteration* ``k`` of ``T`` total: over the first
  ``int(T * pct_start)`` steps the lr rises along a half cosine from
  ``lr_max / div_factor`` to ``lr_max``; over the rest it falls along a half
  cosine to ``lr_max / div_factor / final_div_factor``. ``beta1`` mirrors it:
  ``moms[0] -> moms[1]`` while the lr rises, ``moms[1] -> moms[0]`` while it falls.
- Gradients are clipped to a total L2 norm (10) before every step.

The schedule is a pure function of the iteration, so its state (the settings
and the last step) is a handful of numbers that a checkpoint stores and checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Iterable, Tuple

import torch

from cornerpoint3d.errors import InputError


@dataclass(frozen=True)
class OneCycleSettings:
    """The numbers that define one cycle (see the module docstring)."""

    total_steps: int
    lr_max: float
    div_factor: float = 10.0
    final_div_factor: float = 1e4
    pct_start: float = 0.4
    moms: Tuple[float, float] = (0.95, 0.85)

    def __post_init__(self) -> None:
        if self.total_steps < 1:
            raise ValueError(f"total_steps must be >= 1, got {self.total_steps}")
        if not 0.0 < self.pct_start < 1.0:
            raise ValueError(f"pct_start must be in (0, 1), got {self.pct_start}")
        if self.lr_max <= 0 or self.div_factor <= 0 or self.final_div_factor <= 0:
            raise ValueError("lr_max, div_factor and final_div_factor must be > 0")


def cosine_between(start: float, end: float, fraction: float) -> float:
    """Half-cosine interpolation: ``start`` at fraction 0, ``end`` at fraction 1."""
    return end + (start - end) / 2.0 * (math.cos(math.pi * fraction) + 1.0)


class OneCycleSchedule:
    """Sets ``lr`` and ``beta1`` of every param group of ``optimizer`` for iteration ``k``.

    Call :meth:`apply` with the 0-based iteration before that iteration's
    ``optimizer.step()``.
    """

    def __init__(self, optimizer: torch.optim.Optimizer, settings: OneCycleSettings):
        self.optimizer = optimizer
        self.settings = settings
        self.rise_steps = max(1, int(settings.total_steps * settings.pct_start))
        self.last_step = -1

    def values_at(self, step: int) -> Tuple[float, float]:
        """``(lr, beta1)`` at 0-based iteration ``step``."""
        s = self.settings
        low = s.lr_max / s.div_factor
        if step < self.rise_steps:
            frac = step / self.rise_steps
            return cosine_between(low, s.lr_max, frac), cosine_between(s.moms[0], s.moms[1], frac)
        fall_steps = max(1, s.total_steps - self.rise_steps)
        frac = min(1.0, (step - self.rise_steps) / fall_steps)
        return (cosine_between(s.lr_max, low / s.final_div_factor, frac),
                cosine_between(s.moms[1], s.moms[0], frac))

    def apply(self, step: int) -> Tuple[float, float]:
        lr, beta1 = self.values_at(step)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
            group["betas"] = (beta1, group["betas"][1])
        self.last_step = step
        return lr, beta1

    def state_dict(self) -> Dict[str, Any]:
        s = self.settings
        return {"total_steps": s.total_steps, "lr_max": s.lr_max, "div_factor": s.div_factor,
                "final_div_factor": s.final_div_factor, "pct_start": s.pct_start,
                "moms": list(s.moms), "last_step": self.last_step}

    def load_state_dict(self, state: Dict[str, Any]) -> None:
        """Restore the last step; the settings must match the ones this run was built with."""
        for key, value in self.state_dict().items():
            if key == "last_step":
                continue
            theirs = list(state[key]) if key == "moms" else state[key]
            if theirs != value:
                raise InputError(f"checkpoint schedule '{key}' is {theirs!r} but this run has "
                                 f"{value!r}; resume with the config the run started with")
        self.last_step = int(state["last_step"])


def build_adam_onecycle(params: Iterable[torch.nn.Parameter], settings: OneCycleSettings,
                        weight_decay: float = 0.01, beta2: float = 0.99,
                        eps: float = 1e-8, fused: bool = False) -> Tuple[torch.optim.AdamW, OneCycleSchedule]:
    """Adam with decoupled weight decay on every parameter, and its one-cycle schedule.

    The optimiser starts at the schedule's iteration-0 values. ``fused`` runs torch's fused
    update (one kernel over all parameters) instead of its per-parameter loop: the same
    arithmetic to float rounding, not bit for bit.
    """
    trainable = [p for p in params if p.requires_grad]
    optimizer = torch.optim.AdamW(trainable, lr=settings.lr_max / settings.div_factor,
                                  betas=(settings.moms[0], beta2), eps=eps, weight_decay=weight_decay,
                                  fused=True if fused else None)  # None: torch's default, the loop
    schedule = OneCycleSchedule(optimizer, settings)
    schedule.apply(0)
    schedule.last_step = -1
    return optimizer, schedule


def clip_gradients(params: Iterable[torch.nn.Parameter], max_norm: float) -> float:
    """Clip the total L2 gradient norm to ``max_norm``; returns the norm before clipping."""
    grads = [p for p in params if p.grad is not None]
    if not grads:
        return 0.0
    return float(torch.nn.utils.clip_grad_norm_(grads, max_norm))
