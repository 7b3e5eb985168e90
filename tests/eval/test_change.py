"""Mid-episode changes as conditions: the spec (YAML / command line mapping) and its errors,
the env's body changing at the right step on the condition's own envs only, and the metrics
split before and after the change on scripted robots with hand-computed answers."""

from __future__ import annotations

import pytest
import torch

from embodyrl.eval.change import AFTER, BEFORE, summarize_split
from embodyrl.eval.locomotion import evaluate_trials
from embodyrl.eval.metrics import summarize
from embodyrl.tasks.condition_env import change_index, make_condition_env
from embodyrl.tasks.conditions import parse_condition, resolve_conditions
from tests.eval.scripted_robot import ScriptedRobot, still_policy

T, DT = 50, 0.02
FR_CHANGE = {
    "name": "fr_change",
    "command": {"vx": 0.5},
    "change": {"at_s": 5.0, "joint_limit_scale": {"FR": 0.1}},
}


def test_a_change_parses_and_round_trips_through_its_config():
    cond = parse_condition(FR_CHANGE)
    assert cond.change.at_s == 5.0 and cond.change.values == {"joint_limit_scale": {"FR": 0.1}}
    assert parse_condition(cond.as_config()) == cond
    assert change_index(cond, None) == 250  # 5 s at 50 Hz: the step that starts at 5.0 s
    assert resolve_conditions([FR_CHANGE])[0] == cond  # inline, as on the command line


@pytest.mark.parametrize(
    "change, words",
    [
        ("soon", ["change='soon'", "at_s"]),
        ({"joint_limit_scale": {"FR": 0.1}}, ["change.at_s=None", "> 0"]),
        ({"at_s": -1.0, "trunk_mass_offset": 5.0}, ["change.at_s=-1.0"]),
        ({"at_s": 1.0}, ["(none)", "trunk_mass_offset"]),
        ({"at_s": 1.0, "mass": 5.0}, ["['mass']", "trunk_mass_offset"]),
        ({"at_s": 1.0, "joint_limit_scale": {"FX": 0.1}}, ["change.joint_limit_scale", "FX"]),
        ({"at_s": 1.0, "joint_limit_scale": {"FR": 2.0}}, ["change.joint_limit_scale"]),
    ],
)
def test_a_bad_change_names_the_key_and_the_value(change, words):
    with pytest.raises(ValueError) as e:
        parse_condition({**FR_CHANGE, "change": change})
    assert "fr_change" in str(e.value)
    for w in words:
        assert w in str(e.value)


def test_a_change_outside_the_episode_is_refused_before_any_env_exists():
    cond = parse_condition({**FR_CHANGE, "change": {"at_s": 30.0, "trunk_mass_offset": 5.0}})
    with pytest.raises(ValueError, match=r"change.at_s=30.0 is control step 1500.*\[1, 1000\)"):
        change_index(cond, None)


def test_the_body_changes_at_the_step_that_starts_at_at_s_on_its_own_envs_only():
    changed = parse_condition(
        {
            "name": "rl_locked_then_fr",
            "command": {"vx": 0.5},
            "joint_limit_scale": {"RL": 0.0},
            "change": {"at_s": 0.1, "joint_limit_scale": {"FR": 0.1}, "trunk_mass_offset": 3.0},
        }
    )
    still = parse_condition(
        {"name": "still", "command": {"vx": 0.5}, "change": {"at_s": 0.1, "friction": 0.5}}
    )
    env = make_condition_env([changed, still], 2, seed=0, band=None, nthread=1)
    td = env.reset()
    scales, masses = [], []
    for _ in range(7):
        td = env.step(td.set("action", torch.zeros(4, 12)))
        scales.append(td["next", "embodiment", "joint_limit_scale"].clone())
        masses.append(td["next", "embodiment", "trunk_mass_offset"][:, 0].clone())
        td = td["next"]
    env.close()
    before, after = torch.tensor([1.0, 1.0, 0.0, 1.0]), torch.tensor([1.0, 0.1, 0.0, 1.0])
    for i in range(5):  # steps 0..4 run before t = 0.1 s
        assert torch.equal(scales[i][:2], before.expand(2, 4)), i
    for i in (5, 6):  # step 5 starts at 0.1 s: the change, the locked RL leg kept
        assert torch.allclose(scales[i][:2], after.expand(2, 4)), i
        assert torch.allclose(masses[i][:2], torch.full((2,), 3.0))
    for s in scales:  # the other condition's envs keep intact legs
        assert torch.equal(s[2:], torch.ones(2, 4))


def walkers(fall_step):
    n = len(fall_step)
    return ScriptedRobot(
        command=[[0.5, 0.0, 0.0]] * n,
        velocity=[[0.5, 0.0]] * n,
        yaw_rate=[0.0] * n,
        fall_step=fall_step,
        episode_length=T,
        dt=DT,
    )


def test_metrics_split_at_the_change_with_known_answers():
    k = 20  # the change's first step index
    # env 0 never falls; env 1 falls on step 10 (before the change), env 2 on step 30 (after)
    per_trial = evaluate_trials(walkers([None, 10, 30]), still_policy(), split_at=k)
    before, after = per_trial[BEFORE], per_trial[AFTER]
    assert before["return"].tolist() == [20.0, 9.0, 20.0]
    assert after["return"].tolist() == [30.0, 0.0, 9.0]  # env 1 failed before: zero after
    assert before["failed"].tolist() == [False, True, False]
    assert after["failed"].tolist() == [False, True, True]
    assert after["fail_step"].tolist() == [30, 0, 9]
    # distance after the change starts from where the robot was at the change
    assert after["distance_m"][0].item() == pytest.approx(0.5 * 30 * DT, rel=1e-5)
    assert before["distance_m"][0].item() == pytest.approx(0.5 * 20 * DT, rel=1e-5)
    s = summarize_split(per_trial, k, DT)
    assert s["change_s"] == pytest.approx(k * DT)
    assert s["alive_at_change"] == pytest.approx(2 / 3)
    assert s[BEFORE]["survival"] == pytest.approx(2 / 3)
    assert s[AFTER]["survival"] == pytest.approx(1 / 3)
    assert s[AFTER]["episode_s"] == pytest.approx((T - k) * DT)


def test_a_trial_failed_before_the_change_takes_nothing_from_the_next_episode():
    """Its first after-change step is the reset episode's: a spike or blow-up there is not its."""
    from embodyrl.eval.change import split_metrics
    from embodyrl.eval.metrics import trial_metrics
    from embodyrl.eval.rollout import PROBE, run_trials
    from embodyrl.keys import BLOWUP, NEXT

    k, env = 20, walkers([None, 10])  # env 1 falls on step 10 and is reset
    traj = run_trials(env, still_policy(), T)
    steps = traj["steps"]
    steps[NEXT, PROBE, "joint_vel"][1, k] = 30.0  # the next episode's spike, at the change
    steps[NEXT, BLOWUP][1, k] = True
    whole = trial_metrics(traj, DT, env.cfg.rewards)
    after = split_metrics(traj, k, whole["fail_step"], DT, env.cfg.rewards)[AFTER]
    assert after["failed"].tolist() == [False, True] and after["fell"].tolist() == [False, True]
    assert after["overspeed"].tolist() == [False, False]
    assert after["blowup"].tolist() == [False, False]
    assert torch.isnan(after["joint_speed"][1]).all()  # none of its speeds after the change
    assert summarize(after, DT)["joint_speed_max"] == pytest.approx(1.0)  # env 0's alone


def test_a_split_outside_the_rollout_is_refused():
    with pytest.raises(ValueError, match="change step index 50"):
        evaluate_trials(walkers([None]), still_policy(), split_at=T)
