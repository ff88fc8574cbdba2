"""adam_onecycle: schedule values at known steps, decoupled weight decay, clipping, state."""

from __future__ import annotations

import math

import pytest
import torch

from cornerpoint3d.engine.optim import OneCycleSettings, build_adam_onecycle, clip_gradients
from cornerpoint3d.errors import InputError


def _build(total=1000, lr=0.003, wd=0.01, params=None):
    params = params if params is not None else [torch.nn.Parameter(torch.ones(3))]
    return build_adam_onecycle(params, OneCycleSettings(total_steps=total, lr_max=lr), weight_decay=wd)


def test_schedule_values_at_known_steps():
    _, sched = _build()
    lr0, m0 = sched.values_at(0)
    assert lr0 == pytest.approx(3e-4) and m0 == pytest.approx(0.95)
    lr_peak, m_peak = sched.values_at(400)  # int(1000 * 0.4): the top of the cycle
    assert lr_peak == pytest.approx(3e-3) and m_peak == pytest.approx(0.85)
    lr_mid, m_mid = sched.values_at(200)  # half-way up: the cosine's midpoint
    assert lr_mid == pytest.approx((3e-4 + 3e-3) / 2) and m_mid == pytest.approx(0.90)
    lr_down, m_down = sched.values_at(700)  # half-way down
    assert lr_down == pytest.approx((3e-3 + 3e-8) / 2) and m_down == pytest.approx(0.90)
    lr_end, m_end = sched.values_at(1000)
    assert lr_end == pytest.approx(3e-8) and m_end == pytest.approx(0.95)
    # a quarter of the way up follows the half cosine, not a line
    lr_q, _ = sched.values_at(100)
    assert lr_q == pytest.approx(3e-3 + (3e-4 - 3e-3) / 2 * (math.cos(math.pi / 4) + 1))
    lrs = [sched.values_at(k)[0] for k in range(1000)]
    assert all(a <= b for a, b in zip(lrs[:400], lrs[1:401]))
    assert all(a >= b for a, b in zip(lrs[400:-1], lrs[401:]))


def test_apply_sets_lr_and_beta1_and_keeps_beta2():
    opt, sched = _build()
    assert opt.param_groups[0]["betas"] == pytest.approx((0.95, 0.99))
    sched.apply(400)
    assert opt.param_groups[0]["lr"] == pytest.approx(3e-3)
    assert opt.param_groups[0]["betas"] == pytest.approx((0.85, 0.99))


def test_weight_decay_is_decoupled_from_the_gradient():
    p = torch.nn.Parameter(torch.full((4,), 2.0))
    opt, sched = _build(total=10, lr=0.1, wd=0.5, params=[p])
    lr, _ = sched.apply(0)
    p.grad = torch.zeros(4)  # zero gradient: Adam's step is 0, only the decay acts
    opt.step()
    assert torch.allclose(p.detach(), torch.full((4,), 2.0 * (1 - lr * 0.5)))


def test_adam_step_with_bias_correction():
    p = torch.nn.Parameter(torch.zeros(1))
    opt, sched = _build(total=10, lr=0.1, wd=0.0, params=[p])
    lr, _ = sched.apply(0)
    p.grad = torch.tensor([3.0])
    opt.step()
    # first Adam step moves by lr * g / |g| (bias-corrected moments), independent of beta1
    assert p.item() == pytest.approx(-lr, rel=1e-6)


def test_gradient_clipping_to_norm_10():
    a, b = torch.nn.Parameter(torch.zeros(2)), torch.nn.Parameter(torch.zeros(2))
    a.grad, b.grad = torch.tensor([30.0, 0.0]), torch.tensor([0.0, 40.0])
    norm = clip_gradients([a, b], 10.0)
    assert norm == pytest.approx(50.0)
    assert torch.cat([a.grad, b.grad]).norm().item() == pytest.approx(10.0, rel=1e-5)


def test_schedule_state_round_trip_and_mismatch():
    _, sched = _build()
    sched.apply(123)
    state = sched.state_dict()
    _, other = _build()
    other.load_state_dict(state)
    assert other.last_step == 123
    _, different = _build(total=2000)
    with pytest.raises(InputError, match="total_steps"):
        different.load_state_dict(state)


def test_settings_are_validated():
    with pytest.raises(ValueError):
        OneCycleSettings(total_steps=0, lr_max=0.01)
    with pytest.raises(ValueError):
        OneCycleSettings(total_steps=10, lr_max=0.01, pct_start=1.0)


def _steps(fused: bool, n: int = 25):
    """``n`` scheduled AdamW steps of a few parameters on fixed random gradients."""
    g = torch.Generator().manual_seed(3)
    params = [torch.nn.Parameter(torch.randn(shape, generator=g)) for shape in ((16, 8), (8,), (3, 16))]
    opt, sched = build_adam_onecycle(params, OneCycleSettings(total_steps=n, lr_max=0.01), weight_decay=0.01,
                                     fused=fused)
    for k in range(n):
        sched.apply(k)
        for p in params:
            p.grad = torch.randn(p.shape, generator=g)
        opt.step()
    return params, opt


def test_the_fused_step_is_the_same_update_to_float_rounding():
    """``fused=True`` is torch's fused AdamW: the loop's update (the schedule's lr and beta1 each
    step, decoupled decay) to rounding, with the same state to resume from; the default is the loop."""
    loop, loop_opt = _steps(fused=False)
    fused, fused_opt = _steps(fused=True)
    assert not loop_opt.param_groups[0].get("fused")
    assert fused_opt.param_groups[0]["fused"]
    moved = max((a - b).abs().max().item() for a, b in zip(loop, _steps(fused=False, n=1)[0]))
    assert moved > 1e-3  # the steps move the weights, so the comparison below means something
    for a, b in zip(loop, fused):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    for p_loop, p_fused in zip(loop, fused):
        for key in ("exp_avg", "exp_avg_sq"):
            torch.testing.assert_close(loop_opt.state[p_loop][key], fused_opt.state[p_fused][key],
                                       rtol=1e-5, atol=1e-7)


def test_a_fused_run_resumed_from_its_state_continues_bit_for_bit():
    """A checkpoint's optimiser state restores a fused AdamW exactly (the trainer's resume path)."""
    def make(params):
        return build_adam_onecycle(params, OneCycleSettings(total_steps=10, lr_max=0.01), fused=True)

    g = torch.Generator().manual_seed(5)
    grads = [torch.randn(6, generator=g) for _ in range(10)]
    straight = torch.nn.Parameter(torch.ones(6))
    opt, sched = make([straight])
    for k, grad in enumerate(grads):
        sched.apply(k)
        straight.grad = grad.clone()
        opt.step()
    resumed = torch.nn.Parameter(torch.ones(6))
    opt, sched = make([resumed])
    for k, grad in enumerate(grads[:4]):
        sched.apply(k)
        resumed.grad = grad.clone()
        opt.step()
    state, weights = opt.state_dict(), resumed.detach().clone()
    again = torch.nn.Parameter(weights)
    opt, sched = make([again])
    opt.load_state_dict(state)
    assert opt.param_groups[0]["fused"]
    for k, grad in enumerate(grads[4:], start=4):
        sched.apply(k)
        again.grad = grad.clone()
        opt.step()
    assert torch.equal(again.detach(), straight.detach())
