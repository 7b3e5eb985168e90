"""``Go2EnvConfig.clamp_targets_to_joint_range``: a scaled joint range as a target clamp
(default) or as a physical limit only, which the full-range PD targets press against."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import numpy as np
import pytest
import torch

from embodyrl.embodiment import scaled_joint_range
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.robots.go2 import constants as go2

J = go2.NUM_JOINTS
HOME = torch.tensor(go2.HOME_POSE)
FR = slice(3, 6)
FULL_RANGE = np.array(go2.JOINT_RANGES)


def _limited_env(clamp: bool) -> tuple[Go2Env, torch.Tensor]:
    """Env 0: FR leg locked (scale 0); env 1: FR leg at range scale 0.3."""
    env = Go2Env(2, seed=0, cfg=Go2EnvConfig(clamp_targets_to_joint_range=clamp), nthread=1)
    scale = torch.ones(2, J)
    scale[0, FR], scale[1, FR] = 0.0, 0.3
    ranges = scaled_joint_range(env.body.joint_range, env.body.nominal, scale)
    env.set_embodiment(None, joint_range=ranges)
    return env, ranges


def _full_action_run(env: Go2Env) -> tuple[torch.Tensor, torch.Tensor]:
    """+clip on every joint for 15 steps, then -clip for 15: (q [T, N, J], torque [T, N, J])."""
    td, c = env.reset(), env.cfg.action_clip
    qs, torques = [], []
    for a in [c] * 15 + [-c] * 15:
        td = env.step(td.set("action", torch.full((2, J), a)))["next"]
        state = env.physics_state()
        qs.append(state["joint_pos"])
        torques.append(state["joint_torque"])
    return torch.stack(qs), torch.stack(torques)


@pytest.fixture(scope="module")
def runs() -> dict[bool, tuple[Go2Env, torch.Tensor, torch.Tensor, torch.Tensor]]:
    """Per clamp mode: (env, scaled ranges, q [T, N, J], torque [T, N, J])."""
    out = {}
    for clamp in (True, False):
        env, ranges = _limited_env(clamp)
        out[clamp] = (env, ranges, *_full_action_run(env))
    return out


def test_default_clamps_targets_to_the_scaled_range(runs):
    assert Go2EnvConfig().clamp_targets_to_joint_range is True
    env, ranges, _, torque = runs[True]
    for i in range(2):
        np.testing.assert_allclose(env.sim.models[i].actuator_ctrlrange, ranges[i], atol=1e-6)
        np.testing.assert_allclose(env.sim.models[i].jnt_range[1:], ranges[i], atol=1e-6)
    # Locked joint: the clamped target is its home position, so the servo barely pushes.
    assert torque[:, 0, FR].abs().max() < 2.0


def test_without_clamp_the_range_is_a_physical_limit_only(runs):
    env, ranges, q, torque = runs[False]
    for i in range(2):
        np.testing.assert_allclose(env.sim.models[i].actuator_ctrlrange, FULL_RANGE, atol=1e-6)
        np.testing.assert_allclose(env.sim.models[i].jnt_range[1:], ranges[i], atol=1e-6)
    # The locked leg holds at full action in both directions ...
    assert (q[:, 0, FR] - HOME[FR]).abs().max() < 0.05
    # The 0.3 leg stays near its limits: the soft limit (solref 2 dt = 0.01 s) gives up to about
    # 0.09 rad under the full servo torque plus the falling robot's load.
    lo, hi = ranges[1, FR, 0], ranges[1, FR, 1]
    assert (q[:, 1, FR] >= lo - 0.12).all() and (q[:, 1, FR] <= hi + 0.12).all()
    # ... while its servo presses against the limit: a target ~1 rad away (kp 20) gives
    # tens of N m, where the clamped servo (test above) gives under 2.
    assert (torque[:, 0, FR].abs().amax(0) > 15.0).all()


def test_clamp_mode_must_be_a_bool():
    with pytest.raises(TypeError, match="clamp_targets_to_joint_range"):
        Go2EnvConfig(clamp_targets_to_joint_range="no")
