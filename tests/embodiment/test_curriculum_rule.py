"""The curriculum: its rule in isolation, then on a Go2Env where episodes succeed (full
length, tracked) or fail (too short, or not tracked), per env and observable."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import step_mdp

from embodyrl.embodiment import Curriculum, EmbodimentRandomization
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.config import CommandConfig

EPISODE = 5


def test_rule_rises_falls_and_clamps():
    c = Curriculum()
    level = torch.tensor([[0.5], [0.5], [1.0], [0.0]])
    ok = c.success(torch.tensor([1000, 999, 1000, 1000]), torch.tensor([0.4, 0.1, 0.2, 0.41]), 1000)
    assert ok.tolist() == [True, False, True, False]
    new = c.update(level, ok)
    assert new.squeeze(-1).tolist() == pytest.approx([0.51, 0.49, 1.0, 0.0])
    assert c.penalty_scale(torch.tensor([0.0, 0.5, 1.0])).tolist() == pytest.approx(
        [0.3, 0.65, 1.0]
    )


def make(curriculum: Curriculum, n: int = 4, vx: float = 0.0) -> TransformedEnv:
    commands = CommandConfig(vx=(vx, vx), vy=(0.0, 0.0), yaw_rate=(0.0, 0.0), zero_prob=0.0)
    cfg = Go2EnvConfig(episode_length=EPISODE, commands=commands)
    t = EmbodimentRandomization(curriculum=curriculum, seed=0)
    return TransformedEnv(Go2Env(n, seed=0, cfg=cfg, nthread=1), t)


def run_episodes(env: TransformedEnv, episodes: int):
    n = env.batch_size[0]
    policy = lambda td: td.set("action", torch.zeros(n, 12))  # noqa: E731
    return env.rollout(episodes * EPISODE, policy, break_when_any_done=False)


def test_successful_episodes_raise_the_level_and_the_penalty_scale():
    env = make(Curriculum(initial_level=0.5))
    data = run_episodes(env, 3)
    level = data["next", "embodiment", "curriculum_level"][..., 0]
    # levels seen in episodes 1, 2, 3: each reset after a full, tracked episode raised it
    expected = torch.tensor([0.5, 0.51, 0.52]).repeat_interleave(EPISODE)
    assert torch.allclose(level, expected.expand_as(level))
    t = env.transform
    assert torch.allclose(env.base_env.penalty_scale(), torch.full((4,), 0.3 + 0.7 * 0.52))
    m = t.metrics()  # rollout does not reset after its last step: 2 ended episodes per env
    assert m["curriculum/level_mean"] == pytest.approx(0.52) and m["curriculum/success_rate"] == 1.0
    assert m["curriculum/episodes"] == 8.0


def test_short_or_untracked_episodes_lower_the_level():
    short = make(Curriculum(initial_level=0.5, episode_length=1000))  # episodes end after 5
    run_episodes(short, 3)
    assert torch.allclose(short.transform.curriculum_level, torch.full((4, 1), 0.48))
    untracked = make(Curriculum(initial_level=0.5), vx=1.0)  # standing still misses 1 m/s
    run_episodes(untracked, 3)
    assert torch.allclose(untracked.transform.curriculum_level, torch.full((4, 1), 0.48))


def test_level_moves_only_for_the_envs_that_reset_and_sets_their_ranges():
    env = make(Curriculum(initial_level=0.0), n=3)
    t = env.transform
    td = env.reset()
    assert td["embodiment", "trunk_mass_offset"].eq(0.0).all()  # level 0: nominal draws
    assert env.base_env.penalty_scale().eq(0.3).all()
    for _ in range(EPISODE):
        td = step_mdp(env.step(td.set("action", torch.zeros(3, 12))))
    td["_reset"] = torch.tensor([[True], [False], [False]])
    t.curriculum_level[0] = 0.5  # pretend env 0 had climbed; its success moves it to 0.51
    td = env.reset(td)
    assert t.curriculum_level.squeeze(-1).tolist() == pytest.approx([0.51, 0.0, 0.0])
    assert td["embodiment", "curriculum_level"].squeeze(-1).tolist() == pytest.approx([0.51, 0, 0])
    offset = td["embodiment", "trunk_mass_offset"][:, 0]
    assert -3.0 * 0.51 <= offset[0] <= 7.0 * 0.51 and offset[0] != 0.0
    assert offset[1:].eq(0.0).all()
    assert env.base_env.penalty_scale().tolist() == pytest.approx([0.3 + 0.7 * 0.51, 0.3, 0.3])


def test_without_curriculum_the_level_is_one_and_penalties_are_untouched():
    cfg = Go2EnvConfig(episode_length=EPISODE)
    env = TransformedEnv(Go2Env(2, seed=0, cfg=cfg, nthread=1), EmbodimentRandomization(seed=0))
    env.base_env.set_penalty_scale(None, 0.8)
    env.rollout(2 * EPISODE, break_when_any_done=False)
    assert env.transform.curriculum_level.eq(1.0).all()
    assert env.base_env.penalty_scale().eq(0.8).all()
