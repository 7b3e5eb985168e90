"""Condition envs: fixed commands through the env's own ranges, one trial per env drawn from
the evaluation band, several conditions in one batch, reproducible from the seed."""

from __future__ import annotations

import math

import pytest
import torch

from embodyrl.embodiment.terms import TERM_NAMES
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.condition_env import make_condition_env
from embodyrl.tasks.conditions import resolve_conditions

BAND = EvaluationBand()


def reset_state(env):
    td = env.reset()
    return td, env.base_env.physics_state()


def test_a_fixed_command_holds_on_every_env_and_step():
    env = make_condition_env("nominal_lateral", 3, seed=0, band=BAND)
    td = env.reset()
    for _ in range(3):
        td = env.rand_step(td)
        assert torch.equal(td["next", "command"], torch.tensor([[0.0, 0.3, 0.0]]).expand(3, 3))
        td = td["next"]
    assert env.base_env.cfg.sensor_noise.enabled  # the band turns sensor noise on


def test_the_runs_command_sampling_options_cannot_change_a_fixed_command():
    # A run trained with axis-only commands would otherwise zero a forward command in the
    # draws that keep only the vy or yaw axis.
    train_commands = {"axis_only_prob": 1.0, "resample_prob": 0.5, "zero_prob": 0.5}
    env = make_condition_env(
        "nominal_forward", 16, seed=0, env_cfg={"commands": train_commands}, band=BAND
    )
    td = env.reset()
    assert torch.equal(td["command"], torch.tensor([[0.5, 0.0, 0.0]]).expand(16, 3))
    td = env.rand_step(td)
    assert torch.equal(td["next", "command"], torch.tensor([[0.5, 0.0, 0.0]]).expand(16, 3))


def test_each_trial_draws_its_own_start_and_nuisance_values_from_the_band():
    env = make_condition_env("fr_leg_0.3", 6, seed=1, band=BAND)
    td, state = reset_state(env)
    yaw = td["embodiment", "init_yaw"][:, 0]
    assert len(set(yaw.tolist())) == 6 and bool((yaw.abs() <= math.pi).all())
    assert bool((td["embodiment", "init_roll_pitch"].abs() <= BAND.init_roll_pitch[1] + 1e-6).all())
    friction = td["embodiment", "friction"][:, 0]
    assert len(set(friction.tolist())) == 6
    assert bool(((friction >= 0.7) & (friction <= 1.3)).all())
    # the condition's own value is the same in every trial
    assert torch.equal(
        td["embodiment", "joint_limit_scale"], torch.tensor([[1.0, 0.3, 1.0, 1.0]]).expand(6, 4)
    )
    assert len({tuple(q.tolist()) for q in state["base_quat"]}) == 6  # six start headings


def test_without_a_band_every_trial_starts_the_same():
    env = make_condition_env("fr_leg_0.3", 3, seed=1, band=None)
    td, state = reset_state(env)
    assert torch.equal(state["base_quat"], torch.tensor([[1.0, 0.0, 0.0, 0.0]]).expand(3, 4))
    assert not env.base_env.cfg.sensor_noise.enabled


def test_the_same_seed_gives_the_same_trials_and_another_seed_others():
    def draws(seed):
        td = make_condition_env("payload_5kg", 4, seed=seed, band=BAND).reset()
        return torch.cat(
            [td["embodiment", k].reshape(4, -1) for k in TERM_NAMES if k != "push"], -1
        )

    assert torch.equal(draws(7), draws(7))
    assert not torch.equal(draws(7), draws(8))


def test_trial_i_draws_the_same_nuisance_values_in_every_condition():
    env = make_condition_env(
        resolve_conditions(["fr_leg_0.1", "payload_5kg"]), 3, seed=2, band=BAND
    )
    td = env.reset()
    for key in ("init_yaw", "friction", "motor_strength", "nominal_offset"):
        assert torch.equal(td["embodiment", key][:3], td["embodiment", key][3:])
    assert td["embodiment", "joint_limit_scale"][:3, 1].tolist() == pytest.approx([0.1] * 3)
    assert td["embodiment", "trunk_mass_offset"][3:, 0].tolist() == [5.0] * 3
    assert td["embodiment", "trunk_mass_offset"][:3, 0].tolist() == [0.0] * 3


def test_conditions_with_different_commands_cannot_share_an_env():
    with pytest.raises(ValueError, match="differ in command or pushes"):
        make_condition_env(resolve_conditions(["nominal_forward", "nominal_lateral"]), 2, seed=0)
    with pytest.raises(ValueError, match="trials must be an integer >= 1, got 0"):
        make_condition_env("nominal_forward", 0, seed=0)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("friction", (1.2, 0.8), r"band.friction=\(1.2, 0.8\) is inverted"),
        ("motor_strength", (-0.5, 1.0), r"band.motor_strength.*-0.5"),
        ("kp_scale", "wide", "band.kp_scale='wide' must be two numbers"),
        ("sensor_noise", "on", "band.sensor_noise='on' must be true or false"),
    ],
)
def test_bad_bands_are_clear_errors(field, value, message):
    with pytest.raises(ValueError, match=message):
        EvaluationBand(**{field: value})
