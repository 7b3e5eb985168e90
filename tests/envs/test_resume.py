"""Exact resume: ``Go2Env.state_dict()`` taken mid-episode, saved with ``torch.save`` and
read back with ``weights_only=True``, continues bit-identically in a fresh env."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import io

import pytest
import torch

from embodyrl.envs import Go2Env, Go2EnvConfig, SensorNoiseConfig
from embodyrl.robots.go2 import constants as go2

J = go2.NUM_JOINTS
N = 6


def config() -> Go2EnvConfig:
    cfg = Go2EnvConfig(episode_length=7, sensor_noise=SensorNoiseConfig(enabled=True))
    cfg.commands.resample_prob = 0.3  # commands change mid-run: the generator must resume
    return cfg


def drive(env: Go2Env, td, actions):
    """Step with auto-reset; returns (outputs per step, the carried tensordict)."""
    outs = []
    for action in actions:
        td, td_next = env.step_and_maybe_reset(td.set("action", action))
        outs.append(td["next"].clone())
        td = td_next
    return outs, td


def round_trip(state):
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=True)


def test_snapshot_restore_continues_bit_identically():
    g = torch.Generator().manual_seed(0)
    actions = [1.5 * torch.randn(N, J, generator=g) for _ in range(20)]
    env = Go2Env(num_envs=N, seed=11, cfg=config())
    env.set_embodiment([1, 4], trunk_mass=9.0, kp=30.0)
    env.set_start_pose([2], [0.1, -0.1, 1.0])
    env.set_penalty_scale([0, 3], 0.4)
    _, td = drive(env, env.reset(), actions[:10])  # mid-episode, after resets
    snapshot, carried = round_trip(env.state_dict()), td.clone()
    reference, _ = drive(env, td, actions[10:])

    fresh = Go2Env(num_envs=N, seed=11, cfg=config())
    fresh.load_state_dict(snapshot)
    resumed, _ = drive(fresh, carried, actions[10:])
    for ref, res in zip(reference, resumed, strict=True):
        for key in ref.keys(include_nested=True, leaves_only=True):
            assert torch.equal(ref[key], res[key]), key
    assert fresh.blowup_count == env.blowup_count
    assert torch.equal(fresh.start_pose(), env.start_pose())
    assert any(bool(r["done"].any()) for r in reference)  # resets happened after the snapshot


def test_without_the_snapshot_the_run_differs():
    g = torch.Generator().manual_seed(0)
    actions = [1.5 * torch.randn(N, J, generator=g) for _ in range(6)]
    env = Go2Env(num_envs=N, seed=11, cfg=config())
    _, td = drive(env, env.reset(), actions[:3])
    reference, _ = drive(env, td.clone(), actions[3:])
    fresh = Go2Env(num_envs=N, seed=11, cfg=config())
    fresh.reset()
    other, _ = drive(fresh, td.clone(), actions[3:])
    assert not torch.equal(reference[-1]["joint_state"], other[-1]["joint_state"])


def test_state_for_another_batch_size_is_refused():
    state = Go2Env(num_envs=2, seed=0).state_dict()
    with pytest.raises(ValueError, match="2 envs, this env has 3"):
        Go2Env(num_envs=3, seed=0).load_state_dict(state)
