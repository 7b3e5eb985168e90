"""The identification-settling study's arithmetic on scripted traces with known answers."""

from __future__ import annotations

import math

import pytest
import torch

from experiments.identification_settling.study import describe, ema


def test_the_filter_follows_a_step_with_its_time_constant():
    x = torch.cat([torch.zeros(1, 10), torch.ones(1, 200)], 1)
    out = ema(x, tau_s=0.1, dt=0.02)
    # after k steps past the step: 1 - exp(-k dt / tau)
    assert out[0, 10 + 4].item() == pytest.approx(1 - math.exp(-5 * 0.02 / 0.1), rel=1e-5)
    assert torch.equal(ema(x, 0.0, 0.02), x)


def test_a_biased_estimate_never_settles_and_a_noisy_one_settles_once_filtered():
    t, index, dt = 400, 100, 0.02
    truth = torch.cat([torch.zeros(2, index), torch.full((2, t - index), 5.0)], 1)
    est = truth.clone()
    est[0, index:] += 1.5  # bias beyond the 1.0 band
    est[1, index:] += 1.2 * torch.tensor([1.0, -1.0]).repeat((t - index) // 2)  # +-1.2 noise
    out = describe(est, truth, index, torch.full((2,), t), dt)
    assert out["band"] == pytest.approx(1.0) and out["truth_after"] == pytest.approx(5.0)
    assert out["bias_late"] == pytest.approx(0.75, abs=1e-6)  # (1.5 + 0) / 2
    raw, filtered = out["settle_tau_0s"], out["settle_tau_0.2s"]
    assert raw["never_settled"] == 2  # the noisy env leaves the band at every other step
    assert filtered["never_settled"] == 1  # the filter removes the noise, never the bias
