"""LearningRateSchedule: the adaptive KL rule, linear decay, constant, validation, state."""

from __future__ import annotations

import io

import pytest
import torch

from embodyrl.training.lr_schedule import LearningRateSchedule


def make(kind="adaptive", lr=1e-3, target_kl=0.01, min_lr=1e-4, max_lr=1e-2):
    optimizer = torch.optim.SGD([torch.nn.Parameter(torch.zeros(2))], lr=0.5)
    return optimizer, LearningRateSchedule(optimizer, kind, lr, target_kl, min_lr, max_lr)


def lrs(optimizer):
    return [g["lr"] for g in optimizer.param_groups]


def test_sets_the_initial_rate():
    optimizer, schedule = make(lr=2e-3)
    assert schedule.lr == 2e-3 and lrs(optimizer) == [2e-3]


def test_adaptive_rule_and_bounds():
    optimizer, schedule = make(lr=1e-3, target_kl=0.01, min_lr=1e-4, max_lr=1e-2)
    schedule.after_minibatch(0.021)  # > 2 x target: lower by 1.5
    assert schedule.lr == pytest.approx(1e-3 / 1.5) and lrs(optimizer) == [schedule.lr]
    schedule.after_minibatch(0.004)  # < target / 2: raise by 1.5
    assert schedule.lr == pytest.approx(1e-3)
    for kl in (0.005, 0.01, 0.02, -0.001):  # within [target/2, 2 target], or negative: unchanged
        schedule.after_minibatch(kl)
        assert schedule.lr == pytest.approx(1e-3)
    for _ in range(50):
        schedule.after_minibatch(1.0)
    assert schedule.lr == 1e-4 and lrs(optimizer) == [1e-4]  # floored at min_lr
    for _ in range(50):
        schedule.after_minibatch(0.0)
    assert schedule.lr == 1e-2 and lrs(optimizer) == [1e-2]  # capped at max_lr
    schedule.after_iteration(0.5)  # adaptive ignores progress
    assert schedule.lr == 1e-2


def test_linear_decay_reaches_min_lr():
    optimizer, schedule = make("linear", lr=1e-3, min_lr=1e-4)
    schedule.after_minibatch(1.0)  # linear ignores the KL
    assert schedule.lr == 1e-3
    schedule.after_iteration(0.5)
    assert schedule.lr == pytest.approx(5.5e-4) and lrs(optimizer) == [schedule.lr]
    schedule.after_iteration(1.0)
    assert schedule.lr == pytest.approx(1e-4)
    schedule.after_iteration(1.7)  # progress past 1 stays at min_lr
    assert schedule.lr == pytest.approx(1e-4)
    schedule.after_iteration(-1.0)
    assert schedule.lr == pytest.approx(1e-3)


def test_constant_never_moves():
    optimizer, schedule = make("constant", lr=1e-3)
    schedule.after_minibatch(1.0)
    schedule.after_minibatch(0.0)
    schedule.after_iteration(1.0)
    assert schedule.lr == 1e-3 and lrs(optimizer) == [1e-3]


def test_bad_kind_and_bounds():
    with pytest.raises(ValueError, match="cosine"):
        make("cosine")
    with pytest.raises(ValueError, match="min_lr"):
        make(lr=1e-5, min_lr=1e-4)
    with pytest.raises(ValueError, match="max_lr"):
        make(lr=1e-1, max_lr=1e-2)


def test_state_dict_roundtrip():
    _, schedule = make()
    schedule.after_minibatch(0.0)
    state = schedule.state_dict()
    optimizer, other = make()
    assert other.lr != schedule.lr
    other.load_state_dict(state)
    assert other.lr == schedule.lr and lrs(optimizer) == [schedule.lr]
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    assert torch.load(buf, weights_only=True) == state  # plain values: a safe load accepts it
