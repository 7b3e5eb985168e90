"""The world-frame heading term: the target heading integrates the yaw-rate command, restarts
at a reset and at a new command, and survives a state_dict round trip."""

from __future__ import annotations

import math

import torch

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.config import RewardConfig
from embodyrl.envs.kinematics import from_roll_pitch_yaw, wrap_angle, yaw_of
from embodyrl.robots.go2 import constants as go2


def heading_env(n: int = 2) -> Go2Env:
    rewards = RewardConfig(scales={"heading": 1.0}, clip_at_zero=False)
    cfg = Go2EnvConfig(rewards=rewards)
    cfg.commands.resample_prob = 0.0
    return Go2Env(num_envs=n, seed=0, cfg=cfg)


def heading_reward(env: Go2Env, td) -> torch.Tensor:
    raw = env.unweighted_reward_terms({"heading": td["reward_terms", "heading"]})
    return raw["heading"].squeeze(-1)


def test_yaw_of_inverts_from_roll_pitch_yaw_and_wrap_stays_in_range():
    rpy = torch.tensor([[0.05, -0.04, 2.5], [0.0, 0.0, -3.0], [0.02, 0.03, 0.1]])
    torch.testing.assert_close(yaw_of(from_roll_pitch_yaw(rpy)), rpy[:, 2], atol=1e-5, rtol=0)
    wrapped = wrap_angle(torch.tensor([3.5, -3.5, 7.0, 0.2]))
    torch.testing.assert_close(
        wrapped, torch.tensor([3.5 - 2 * math.pi, 2 * math.pi - 3.5, 7.0 - 2 * math.pi, 0.2])
    )


def test_a_robot_told_to_turn_that_stands_still_loses_the_heading_reward():
    env = heading_env()
    env.reset()
    env.command[:] = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # env 1: turn at 1 rad/s
    td = env.reset()
    env.command[:] = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    action = torch.zeros(2, go2.NUM_JOINTS)
    for _ in range(25):  # 0.5 s standing: env 1 falls 0.5 rad behind its heading
        td = env.step(td.set("action", action))["next"]
    reward = heading_reward(env, td)
    assert reward[0] > 0.99  # standing still under a zero command keeps its heading
    expected = math.exp(-(0.5**2) / env.cfg.rewards.heading_sigma)
    assert abs(float(reward[1]) - expected) < 0.05


def test_a_reset_and_a_new_command_restart_the_target_heading():
    env = heading_env()
    env.set_start_pose([0, 1], [0.0, 0.0, 1.2])
    td = env.reset()
    env.command[:] = torch.tensor([0.0, 0.0, 1.0])
    for _ in range(25):  # 0.5 rad behind
        td = env.step(td.set("action", torch.zeros(2, go2.NUM_JOINTS)))["next"]
    assert bool((heading_reward(env, td) < 0.5).all())
    td = env.reset(td.set("_reset", torch.tensor([[True], [False]])))
    env.command[1] = 0.0
    env.command[0] = 0.0
    td = env.step(td.set("action", torch.zeros(2, go2.NUM_JOINTS)))["next"]
    reward = heading_reward(env, td)
    assert reward[0] > 0.99  # reset: the start yaw (1.2 rad) is the target again
    assert reward[1] < 0.5  # not reset: still 0.5 rad behind, and falling no further

    env.cfg.commands.resample_prob = 1.0  # every env draws a new command this step
    td = env.step(td.set("action", torch.zeros(2, go2.NUM_JOINTS)))["next"]
    env.cfg.commands.resample_prob = 0.0
    env.command[:] = 0.0
    td = env.step(td.set("action", torch.zeros(2, go2.NUM_JOINTS)))["next"]
    assert bool((heading_reward(env, td) > 0.99).all())


def test_the_target_heading_is_part_of_the_env_state_and_old_states_still_load():
    env = heading_env()
    td = env.reset()
    env.command[:] = torch.tensor([0.0, 0.0, 1.0])
    for _ in range(5):
        td = env.step(td.set("action", torch.zeros(2, go2.NUM_JOINTS)))["next"]
    state = env.state_dict()
    fresh = heading_env()
    fresh.load_state_dict(state)
    torch.testing.assert_close(fresh._heading_target, env._heading_target, rtol=0, atol=0)

    old = {k: v for k, v in state.items() if k != "heading_target"}  # saved before the term
    older = heading_env()
    older.load_state_dict(old)
    torch.testing.assert_close(
        wrap_angle(older._heading_target - yaw_of(older.sim.qpos[:, 3:7])), torch.zeros(2)
    )


def drift_env(n: int = 2) -> Go2Env:
    rewards = RewardConfig(scales={"heading_drift": -1.0}, clip_at_zero=False)
    cfg = Go2EnvConfig(rewards=rewards, privileged_heading=True)
    cfg.commands.resample_prob = 0.0
    return Go2Env(num_envs=n, seed=0, cfg=cfg)


def test_the_linear_drift_term_and_the_critics_drift_inputs_follow_the_heading_error():
    env = drift_env()
    assert env.observation_spec["privileged"].shape[-1] == 10  # 8 + sin e, 1 - cos e
    td = env.reset()
    torch.testing.assert_close(td["privileged"][:, -2:], torch.zeros(2, 2), atol=1e-6, rtol=0)
    env.command[:] = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])  # env 1: turn at 2 rad/s
    for _ in range(50):  # 1 s standing: env 1 falls 2 rad behind, past the Gaussian's reach
        td = env.step(td.set("action", torch.zeros(2, go2.NUM_JOINTS)))["next"]
    raw = env.unweighted_reward_terms({"heading_drift": td["reward_terms", "heading_drift"]})
    drift = raw["heading_drift"].squeeze(-1)
    assert float(drift[0]) < 0.02
    assert abs(float(drift[1]) - 2.0) < 0.1  # linear: still charged in full far from target
    error = wrap_angle(yaw_of(env.sim.qpos[:, 3:7]) - env._heading_target)
    expected = torch.stack([error.sin(), 1.0 - error.cos()], dim=-1)
    torch.testing.assert_close(td["privileged"][:, -2:], expected, atol=1e-5, rtol=0)
    assert float(td["privileged"][1, -1]) > 1.0  # 1 - cos(-2) = 1.42: the side is known too


def test_without_privileged_heading_the_critic_input_is_unchanged():
    env = heading_env()
    assert env.observation_spec["privileged"].shape[-1] == 8
