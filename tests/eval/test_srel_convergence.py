"""S_rel per point (gap, no gap, oracle below), its capped and uncapped means, and the
convergence time of an estimate after a change, on scripted inputs with known answers."""

from __future__ import annotations

import math

import pytest
import torch

from embodyrl.eval.convergence import (
    convergence_times,
    mean_trace_settling,
    nearest_rank,
    summarize_convergence,
)
from embodyrl.eval.srel import GAP, NO_GAP, ORACLE_BELOW, srel_means, srel_point


def row(ret, half=5.0):
    return {"return": ret, "return_ci_low": ret - half, "return_ci_high": ret + half}


def test_s_rel_is_the_share_of_the_gap_where_the_intervals_are_apart():
    p = srel_point(row(80.0), oracle=row(100.0), no_adaptation=row(50.0))
    assert p["status"] == GAP and p["s_rel"] == pytest.approx(0.6)
    above = srel_point(row(110.0), oracle=row(100.0), no_adaptation=row(50.0))
    assert above["s_rel"] == pytest.approx(1.2) and above["return"] == 110.0  # kept as measured
    below = srel_point(row(40.0), oracle=row(100.0), no_adaptation=row(50.0))
    assert below["s_rel"] == pytest.approx(-0.2)


def test_overlapping_intervals_are_no_gap_and_a_lower_oracle_is_oracle_below():
    overlap = srel_point(row(80.0), oracle=row(100.0), no_adaptation=row(92.0))
    assert overlap["status"] == NO_GAP and overlap["s_rel"] is None
    assert overlap["oracle_return"] == 100.0 and overlap["no_adaptation_return"] == 92.0
    lower = srel_point(row(80.0), oracle=row(50.0), no_adaptation=row(100.0))
    assert lower["status"] == ORACLE_BELOW and lower["s_rel"] is None


def test_an_oracle_equal_to_no_adaptation_is_no_gap_not_a_division_by_zero():
    tie = srel_point(row(80.0), oracle=row(100.0), no_adaptation=row(100.0))  # e.g. band=null
    assert tie["status"] == NO_GAP and tie["s_rel"] is None
    exact = srel_point(row(80.0, 0.0), oracle=row(100.0, 0.0), no_adaptation=row(100.0, 0.0))
    assert exact["status"] == NO_GAP and exact["s_rel"] is None


def test_means_are_capped_at_one_per_point_and_uncapped():
    points = [{"s_rel": 1.5}, {"s_rel": 0.5}, {"s_rel": None}]
    m = srel_means(points)
    assert m["capped"] == pytest.approx(0.75) and m["uncapped"] == pytest.approx(1.0)
    assert m["points_with_gap"] == 2 and m["points"] == 3
    assert srel_means([{"s_rel": None}])["capped"] is None


DT, K = 0.02, 5  # the change first runs at step 5


def test_convergence_time_is_the_first_step_from_which_the_estimate_stays_inside():
    before, after = torch.zeros(4), torch.ones(4)  # a change of 1: the band is +-0.2
    est = torch.zeros(4, 12)
    est[0, 7:] = 1.0  # settles at step 7: 2 steps after the change
    est[1, 6:] = 1.1  # inside from step 6 (1.1 is within 0.2) ...
    est[1, 9] = 0.5  # ... leaves at step 9, back from 10: settles at 10
    est[2, 6:] = 0.7  # stays outside: never
    est[3, 6:] = 1.0  # the env failed at step 3, before the change: no time
    end = torch.tensor([12, 12, 12, 3])
    times = convergence_times(est, before, after, K, DT, end)
    assert times[0].item() == pytest.approx(2 * DT)
    assert times[1].item() == pytest.approx(5 * DT)
    assert math.isinf(times[2].item()) and math.isnan(times[3].item())


def test_an_estimate_outside_at_the_episodes_last_step_never_settled():
    est = torch.ones(1, 10)
    est[0, 9] = 0.0
    assert math.isinf(convergence_times(est, torch.zeros(1), torch.ones(1), 2, DT)[0].item())
    # but a failure at step 9 ends the episode before it: settled at step 3
    end = torch.tensor([9])
    t = convergence_times(est, torch.zeros(1), torch.ones(1), 2, DT, end)
    assert t[0].item() == pytest.approx(DT)


def test_summary_median_p90_and_never_settled():
    times = torch.tensor([0.1, 0.2, 0.3, math.inf, math.nan, 0.4, math.inf, 0.5, 0.6, 0.7, 0.8])
    s = summarize_convergence(times)
    assert s["envs"] == 10 and s["never_settled"] == 2
    assert s["median_s"] == pytest.approx(0.5)  # nearest rank: the 5th of 10 sorted
    assert math.isinf(s["p90_s"])
    assert nearest_rank([3.0, 1.0, 2.0], 50) == 2.0
    assert summarize_convergence(torch.tensor([math.nan]))["median_s"] is None


def test_a_change_index_outside_the_steps_is_refused():
    with pytest.raises(ValueError, match="change index 9"):
        convergence_times(torch.zeros(2, 10), torch.zeros(2), torch.ones(2), 9, DT)


def test_the_mean_trace_settles_where_per_env_noise_averages_out():
    """Two envs alternate +-0.5 around the new truth (each leaves the band of 0.2 every other
    step: never settled), in opposite phase, so their mean sits on the truth from the step
    after the change: the mean trace settles in one step while both envs never do."""
    truth = [0.0] * 5 + [1.0] * 7  # the change is the largest step, between steps 4 and 5
    wobble = torch.tensor([0.5 if i % 2 else -0.5 for i in range(7)])
    est = torch.zeros(2, 12)
    est[0, 5:], est[1, 5:] = 1.0 + wobble, 1.0 - wobble
    per_env = convergence_times(est, torch.zeros(2), torch.ones(2), 4, DT)
    assert torch.isinf(per_env).all()
    assert mean_trace_settling(est.mean(0).tolist(), truth, DT) == pytest.approx(DT)
    lagging = [0.0] * 5 + [0.5, 0.7, 0.9] + [1.0] * 4  # inside from step 7 (0.9 is within 0.2)
    assert mean_trace_settling(lagging, truth, DT) == pytest.approx(3 * DT)
    assert math.isinf(mean_trace_settling([0.0] * 5 + [0.5] * 7, truth, DT))


def test_mean_traces_of_different_lengths_or_a_change_at_the_end_are_refused():
    with pytest.raises(ValueError, match="equally long and >= 2 steps: 3 and 4"):
        mean_trace_settling([0.0, 1.0, 1.0], [0.0, 1.0, 1.0, 1.0], DT)
    with pytest.raises(ValueError, match="the truth changes at its last steps"):
        mean_trace_settling([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], DT)


def test_the_mean_trace_leaves_out_the_steps_after_an_envs_episode_ended():
    from embodyrl.eval.paper.run import _episode_mean

    x = torch.tensor([[1.0, 1.0, 1.0], [3.0, 99.0, 99.0]])  # env 1's episode ends after step 0
    assert _episode_mean(x, torch.tensor([3, 1])) == [2.0, 1.0, 1.0]
    gone = _episode_mean(x, torch.tensor([1, 1]))
    assert gone[0] == 2.0 and all(math.isnan(v) for v in gone[1:])  # none left: a gap
