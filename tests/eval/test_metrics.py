"""The evaluation's numbers on scripted robots with hand-computed answers: the failure rule
(fall, overspeed), post-failure steps as zero, world-frame distance (a circling robot goes
nowhere), heading, per-axis velocities, the joint-speed distribution and the intervals."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict

from embodyrl.eval.locomotion import evaluate_policy, evaluate_trials
from embodyrl.eval.metrics import FailureRule, mean_interval, summarize, wilson_interval
from tests.eval.scripted_robot import FULL_CIRCLE, ScriptedRobot, still_policy

T, DT = 50, 0.02


def walker(n=1, **kw):
    """Robots that track a 0.5 m/s forward command perfectly unless told otherwise."""
    args = {"command": [[0.5, 0.0, 0.0]] * n, "velocity": [[0.5, 0.0]] * n, "yaw_rate": [0.0] * n}
    args.update(kw)
    return ScriptedRobot(episode_length=T, dt=DT, **args)


def test_a_perfect_walker_survives_with_full_marks():
    r = evaluate_policy(walker(start_yaw=[1.0]), still_policy())
    assert r["survival"] == 1.0 and r["fell"] == 0.0 and r["overspeed"] == 0.0
    assert r["time_to_failure_s"] is None and r["time_alive_s"] == pytest.approx(T * DT)
    assert r["tracking_xy"] == pytest.approx(1.0) and r["tracking_yaw"] == pytest.approx(1.0)
    # world-frame progress along the command turned by the start heading of 1 rad
    assert r["distance_m"] == pytest.approx(0.5 * T * DT, rel=1e-5)
    assert r["commanded_distance_m"] == pytest.approx(0.5 * T * DT)
    assert r["heading_deviation_rad"] == pytest.approx(0.0, abs=1e-5)
    assert r["vx"] == pytest.approx(0.5) and r["cmd_vx"] == pytest.approx(0.5)
    assert r["return"] == pytest.approx(T)


def test_a_fall_at_a_known_step_counts_the_rest_of_the_episode_as_zero():
    k = 20  # terminates on the 20th step: 19 steps count
    r = evaluate_policy(walker(fall_step=[k]), still_policy())
    assert r["survival"] == 0.0 and r["fell"] == 1.0 and r["overspeed"] == 0.0
    assert r["time_to_failure_s"] == pytest.approx((k - 1) * DT)
    assert r["tracking_xy"] == pytest.approx((k - 1) / T)  # not 1.0, the alive-steps average
    assert r["vx"] == pytest.approx(0.5 * (k - 1) / T)
    assert r["distance_m"] == pytest.approx(0.5 * (k - 1) * DT, rel=1e-5)
    assert r["return"] == pytest.approx(k - 1)
    assert r["progress_speed"] == pytest.approx(r["distance_m"] / (T * DT))


def test_one_joint_over_the_speed_limit_is_a_failure_and_the_rule_is_configurable():
    robots = walker(spike_step=[10])
    r = evaluate_policy(robots, still_policy())
    assert r["survival"] == 0.0 and r["overspeed"] == 1.0 and r["fell"] == 0.0
    assert r["time_to_failure_s"] == pytest.approx(9 * DT)
    assert r["joint_speed_max"] == pytest.approx(20.0)  # the failing step is in the distribution
    assert r["joint_speed_p50"] == pytest.approx(1.0) and r["joint_speed_p99"] == pytest.approx(1.0)
    lenient = evaluate_policy(walker(spike_step=[10]), still_policy(), rule=FailureRule(25.0))
    off = evaluate_policy(walker(spike_step=[10]), still_policy(), rule=FailureRule(None))
    assert lenient["survival"] == 1.0 and off["survival"] == 1.0
    assert off["joint_speed_max"] == pytest.approx(20.0)


@pytest.mark.parametrize(
    ("spike", "fails"),
    [(14.99, False), (15.0, False), (15.01, True), (-15.01, True)],
)
def test_the_default_rule_fails_a_trial_only_above_15_rad_s(spike, fails):
    """The paper: a trial fails when any joint velocity *exceeds* 15 rad/s, so exactly 15
    survives; the sign of the velocity does not matter."""
    r = evaluate_policy(walker(spike_step=[10], spike_speed=spike), still_policy())
    assert r["survival"] == (0.0 if fails else 1.0)
    assert r["overspeed"] == (1.0 if fails else 0.0)
    assert r["time_alive_s"] == pytest.approx((9 if fails else T) * DT)
    assert r["joint_speed_max"] == pytest.approx(abs(spike))


def test_a_custom_limit_is_the_boundary():
    at = evaluate_policy(walker(spike_step=[10]), still_policy(), rule=FailureRule(20.0))
    below = evaluate_policy(walker(spike_step=[10]), still_policy(), rule=FailureRule(19.99))
    assert at["survival"] == 1.0 and below["survival"] == 0.0 and below["overspeed"] == 1.0


def test_a_circling_robot_scores_well_in_the_body_frame_but_goes_nowhere():
    # body-frame velocity exactly the command, while yawing one full circle per episode
    omega = FULL_CIRCLE / (T * DT)
    r = evaluate_policy(walker(yaw_rate=[omega]), still_policy())
    assert r["tracking_xy"] == pytest.approx(1.0) and r["vx"] == pytest.approx(0.5)
    assert abs(r["distance_m"]) < 0.02 * r["commanded_distance_m"]
    assert r["yaw_rate"] == pytest.approx(omega) and r["tracking_yaw"] < 0.01
    half = evaluate_policy(walker(yaw_rate=[omega / 2]), still_policy())  # half a circle
    assert half["heading_deviation_rad"] == pytest.approx(math.pi, abs=1e-3)


def test_a_turning_command_is_followed_along_its_arc():
    omega = 0.5
    robots = walker(command=[[0.5, 0.0, omega]], yaw_rate=[omega], start_yaw=[-2.0])
    r = evaluate_policy(robots, still_policy())
    assert r["distance_m"] == pytest.approx(r["commanded_distance_m"], rel=1e-3)
    assert r["heading_deviation_rad"] == pytest.approx(0.0, abs=1e-4)


def test_a_fast_turn_is_measured_with_the_mid_step_heading():
    """At 3 rad/s the heading turns 0.06 rad a step: measuring along the heading at the start
    or the end of each step instead of its middle loses 0.2 % of the distance."""
    robots = walker(command=[[0.5, 0.0, 3.0]], yaw_rate=[3.0], start_yaw=[0.5])
    r = evaluate_policy(robots, still_policy())
    assert r["distance_m"] == pytest.approx(r["commanded_distance_m"], rel=2e-5)
    assert r["heading_deviation_rad"] == pytest.approx(0.0, abs=1e-4)


def test_a_sideways_command_is_measured_in_the_world_frame():
    robots = walker(command=[[0.0, 0.5, 0.0]], velocity=[[0.0, 0.5]], start_yaw=[1.0])
    r = evaluate_policy(robots, still_policy())
    assert r["distance_m"] == pytest.approx(r["commanded_distance_m"], rel=1e-5)
    assert r["vy"] == pytest.approx(0.5) and r["cmd_vy"] == pytest.approx(0.5)
    assert r["vx"] == pytest.approx(0.0) and r["cmd_vx"] == pytest.approx(0.0)


def test_the_heading_at_failure_is_the_last_counted_step():
    """Yawing at 1.5 rad/s under a 0.5 rad/s command: a fall on the 2nd step keeps one step
    (heading 0.03 rad against 0.01 commanded); a fall on the 1st keeps none (no deviation)."""
    robots = walker(
        n=3,
        command=[[0.5, 0.0, 0.5], [0.5, 0.0, 1.0], [0.5, 0.0, 0.5]],
        yaw_rate=[1.5, 1.0, 1.5],
        fall_step=[2, None, 1],
    )
    per_trial = evaluate_trials(robots, still_policy())
    assert per_trial.batch_size == (3,)
    torch.testing.assert_close(
        per_trial["heading_deviation_rad"], torch.tensor([0.02, 0.0, 0.0]), atol=1e-5, rtol=0
    )


def test_an_overspeed_on_the_last_step_still_fails():
    r = evaluate_policy(walker(spike_step=[T]), still_policy())
    assert r["survival"] == 0.0 and r["overspeed"] == 1.0 and r["fell"] == 0.0
    assert r["time_alive_s"] == pytest.approx((T - 1) * DT)


def test_trials_are_summarised_together_and_separately():
    robots = walker(n=4, fall_step=[None, 5, None, 30], spike_step=[None, None, 12, None])
    per_trial = evaluate_trials(robots, still_policy())
    assert per_trial["failed"].tolist() == [False, True, True, True]
    assert per_trial["fell"].tolist() == [False, True, False, True]
    assert per_trial["overspeed"].tolist() == [False, False, True, False]
    torch.testing.assert_close(per_trial["time_alive_s"], torch.tensor([50, 4, 11, 29]) * DT)
    assert per_trial["fail_step"].tolist() == [50, 4, 11, 29]
    r = evaluate_policy(walker(n=4, fall_step=[None, 5, None, 30]), still_policy())
    assert r["trials"] == 4 and r["survival"] == 0.5
    assert (r["survival_ci_low"], r["survival_ci_high"]) == pytest.approx(wilson_interval(2, 4))
    returns = mean_interval(torch.tensor([50.0, 4.0, 50.0, 29.0]))
    assert (r["return"], r["return_ci_low"], r["return_ci_high"]) == pytest.approx(returns)
    assert r["blowup"] == 0.0


def test_num_steps_must_stay_inside_the_first_episode():
    with pytest.raises(ValueError, match=r"num_steps=51 must lie in \[1, 50\]"):
        evaluate_policy(walker(), still_policy(), num_steps=51)
    short = evaluate_policy(walker(), still_policy(), num_steps=10)
    assert short["episode_s"] == pytest.approx(10 * DT) and short["return"] == 10
    assert short["progress_speed"] == pytest.approx(0.5, rel=1e-5)  # 0.1 m in 0.2 s


def test_wilson_interval_values():
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson_interval(10, 10) == pytest.approx((0.72247, 1.0), abs=1e-5)
    assert wilson_interval(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-5)
    assert wilson_interval(95, 100) == pytest.approx((0.88825, 0.97846), abs=1e-5)
    with pytest.raises(ValueError, match="trials must be >= 1"):
        wilson_interval(0, 0)


def test_mean_interval_of_the_return():
    mean, low, high = mean_interval(torch.tensor([1.0, 2.0, 3.0, 4.0]))
    half = 1.959964 * math.sqrt(5 / 3) / 2
    assert (mean, low, high) == pytest.approx((2.5, 2.5 - half, 2.5 + half))


def test_mean_interval_of_two_and_of_one():
    mean, low, high = mean_interval(torch.tensor([1.0, 3.0]))
    assert (mean, low, high) == pytest.approx((2.0, 2.0 - 1.959964, 2.0 + 1.959964))
    assert mean_interval(torch.tensor([4.0])) == (4.0, 4.0, 4.0)


def test_failure_rule_rejects_nonsense():
    with pytest.raises(ValueError, match="joint_speed_limit=-1"):
        FailureRule(-1)
    with pytest.raises(ValueError, match="joint_speed_limit='fast'"):
        FailureRule("fast")


def test_joint_speed_percentiles_by_hand():
    """Speeds 0, 1, ..., 99 rad/s over two trials of 50 steps (numpy's linear percentiles):
    median 49.5, p99 98.01, max 99."""
    n, t = 2, 50
    floats = ("time_alive_s", "return", "distance_m", "commanded_distance_m")
    floats += ("heading_deviation_rad", "tracking_xy", "tracking_yaw", "cmd_vx", "cmd_vy")
    floats += ("cmd_yaw_rate", "vx", "vy", "yaw_rate")
    per_trial = TensorDict(
        {
            "joint_speed": torch.arange(100.0).reshape(n, t),
            **{
                k: torch.zeros(n, dtype=torch.bool)
                for k in ("failed", "fell", "overspeed", "blowup")
            },
            **{k: torch.ones(n) for k in floats},
        },
        [n],
    )
    r = summarize(per_trial, dt=0.02)
    assert r["joint_speed_p50"] == pytest.approx(49.5)
    assert r["joint_speed_p99"] == pytest.approx(98.01)
    assert r["joint_speed_max"] == 99.0


def test_wilson_upper_bound_of_all_successes_is_exactly_one():
    """For 16 of 16 the formula's center + half rounds to 1 + 2^-52: clamped to a probability."""
    assert wilson_interval(16, 16)[1] == 1.0


@pytest.mark.parametrize("limit", [0, 0.0])
def test_failure_rule_refuses_a_zero_limit_and_takes_any_positive_one(limit):
    with pytest.raises(ValueError, match=r"must be a number > 0 or null"):
        FailureRule(limit)
    assert FailureRule(0.5).joint_speed_limit == 0.5
