"""``Curriculum.max_yaw_error``: with it set, an episode that misses its yaw-rate command
(e.g. a robot circling, or standing under a turn command) is no success; unset, the yaw rate
is not judged (the default, as before)."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import pytest
import torch
from torchrl.envs import TransformedEnv

from embodyrl.embodiment import Curriculum, EmbodimentRandomization
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.config import CommandConfig

EPISODE = 5


def test_rule_judges_the_yaw_error_only_when_bounded():
    steps, xy = torch.tensor([1000, 1000, 1000]), torch.tensor([0.1, 0.1, 0.5])
    yaw = torch.tensor([0.2, 0.6, 0.0])
    assert Curriculum().success(steps, xy, 1000).tolist() == [True, True, False]
    assert Curriculum().success(steps, xy, 1000, yaw).tolist() == [True, True, False]
    bounded = Curriculum(max_yaw_error=0.3)
    assert bounded.success(steps, xy, 1000, yaw).tolist() == [True, False, False]
    with pytest.raises(ValueError, match="needs mean_yaw_error"):
        bounded.success(steps, xy, 1000)


def test_negative_yaw_bound_is_refused_naming_it():
    with pytest.raises(ValueError, match="max_yaw_error"):
        Curriculum(max_yaw_error=-0.1)


def _turn_in_place_env(curriculum: Curriculum) -> TransformedEnv:
    """Commands: turn at 1 rad/s on the spot; the zero-action robot stands still."""
    commands = CommandConfig(vx=(0.0, 0.0), vy=(0.0, 0.0), yaw_rate=(1.0, 1.0), zero_prob=0.0)
    cfg = Go2EnvConfig(episode_length=EPISODE, commands=commands)
    t = EmbodimentRandomization(curriculum=curriculum, seed=0)
    return TransformedEnv(Go2Env(2, seed=0, cfg=cfg, nthread=1), t)


def _levels_after(curriculum: Curriculum, episodes: int = 3) -> torch.Tensor:
    env = _turn_in_place_env(curriculum)
    policy = lambda td: td.set("action", torch.zeros(2, 12))  # noqa: E731
    env.rollout(episodes * EPISODE, policy, break_when_any_done=False)
    return env.transform.curriculum_level.squeeze(-1)


def test_standing_under_a_turn_command_fails_only_with_the_yaw_bound():
    # xy error is ~0 (the command asks for no translation): a success without the bound ...
    assert _levels_after(Curriculum(initial_level=0.5)).tolist() == pytest.approx([0.52] * 2)
    # ... but a yaw-rate error of ~1 rad/s > 0.5 fails with it.
    level = _levels_after(Curriculum(initial_level=0.5, max_yaw_error=0.5))
    assert level.tolist() == pytest.approx([0.48] * 2)
    # A bound above the error (1 rad/s missed) succeeds again: the error is measured, not 0/inf.
    level = _levels_after(Curriculum(initial_level=0.5, max_yaw_error=1.2))
    assert level.tolist() == pytest.approx([0.52] * 2)


def test_yaw_error_sum_is_checkpointed_only_when_judged():
    assert "episode_yaw_error" not in EmbodimentRandomization(curriculum=True).state_dict()
    env = _turn_in_place_env(Curriculum(max_yaw_error=0.5))
    env.rollout(3, lambda td: td.set("action", torch.zeros(2, 12)), break_when_any_done=False)
    state = env.transform.state_dict()
    assert state["episode_yaw_error"].gt(2.0).all()  # 3 steps x ~1 rad/s missed
    fresh = EmbodimentRandomization(curriculum=Curriculum(max_yaw_error=0.5), seed=0)
    fresh.load_state_dict(state)
    assert torch.equal(fresh.episode_yaw_error, state["episode_yaw_error"])
    del state["episode_yaw_error"]  # a checkpoint from before the bound still loads
    fresh.load_state_dict(state)
    assert fresh.episode_yaw_error.eq(0.0).all() and fresh.episode_yaw_error.shape == (2,)
