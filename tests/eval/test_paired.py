"""Paired comparison on the same trials: known answers on scripted returns."""

from __future__ import annotations

import math

import pytest

from embodyrl.eval.paired import paired_against, paired_difference


def test_a_constant_shift_is_found_even_when_the_trials_spread_widely():
    base = [10.0, 50.0, 90.0, 30.0]
    out = paired_difference([b - 1.0 for b in base], base)
    assert out["mean"] == pytest.approx(-1.0) and out["verdict"] == "below"
    assert out["low"] == pytest.approx(-1.0) and out["high"] == pytest.approx(-1.0)


def test_the_interval_widens_with_the_number_of_points_compared():
    model, base = [1.0, 3.0, 2.0, 4.0], [0.0, 0.0, 0.0, 0.0]
    one, ten = paired_difference(model, base, 1), paired_difference(model, base, 10)
    sd = math.sqrt(sum((x - 2.5) ** 2 for x in model) / 3)  # 1.29
    assert one["high"] - one["mean"] == pytest.approx(1.959964 * sd / 2, rel=1e-5)
    assert ten["high"] - ten["mean"] == pytest.approx(2.807034 * sd / 2, rel=1e-5)  # z(0.9975)
    assert one["verdict"] == "above" and ten["low"] < one["low"]


def test_overlap_is_no_difference_and_bad_input_is_refused():
    assert paired_difference([1.0, -1.0, 2.0], [0.0, 0.0, 0.0])["verdict"] == "no difference"
    with pytest.raises(ValueError, match="got 2 and 3"):
        paired_difference([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="comparisons=0"):
        paired_difference([1.0, 2.0], [1.0, 2.0], comparisons=0)


def test_paired_against_corrects_over_the_points_that_kept_trials():
    results = {
        "a": {
            "latent": {"trial_returns": [0.0, 1.0]},
            "no_adaptation": {"trial_returns": [2.0, 3.0]},
        },
        "b": {
            "latent": {"trial_returns": [5.0, 6.0]},
            "no_adaptation": {"trial_returns": [5.0, 6.0]},
        },
        "c": {"latent": {"return": 1.0}, "no_adaptation": {"trial_returns": [1.0, 1.0]}},
    }
    out = paired_against(results, "latent")
    assert set(out) == {"a", "b"} and out["a"]["verdict"] == "below"
    assert out["b"] == {
        "mean": 0.0,
        "low": 0.0,
        "high": 0.0,
        "trials": 2,
        "verdict": "no difference",
    }
