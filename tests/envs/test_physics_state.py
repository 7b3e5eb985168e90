"""``Go2Env.physics_state()``: the noise-free truth in physical units, after resets and steps,
and the hardware joint-speed termination that reads it."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import pytest
import torch

from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.kinematics import rotate_inverse
from embodyrl.robots.go2 import constants as go2
from embodyrl.robots.go2 import sensor_slice

J = go2.NUM_JOINTS
SHAPES = {
    "base_pos": 3,
    "base_quat": 4,
    "base_lin_vel": 3,
    "base_lin_vel_body": 3,
    "base_ang_vel": 3,
    "joint_pos": J,
    "joint_vel": J,
    "joint_torque": J,
    "height": 1,
}


def test_after_reset_it_is_the_start_pose_at_rest():
    env = Go2Env(num_envs=3, seed=0)
    env.reset()
    s = env.physics_state()
    assert {k: tuple(v.shape) for k, v in s.items()} == {k: (3, w) for k, w in SHAPES.items()}
    torch.testing.assert_close(s["joint_pos"], torch.tensor(go2.HOME_POSE).expand(3, J))
    torch.testing.assert_close(s["base_quat"], torch.tensor([1.0, 0, 0, 0]).expand(3, 4))
    start = go2.STANDING_HEIGHT + env.cfg.init_height_clearance
    torch.testing.assert_close(s["height"], torch.full((3, 1), start))
    for key in ("base_lin_vel", "base_ang_vel", "joint_vel", "joint_torque"):
        assert (s[key] == 0).all(), key


def test_after_steps_it_matches_the_simulator_and_the_privileged_observation():
    env = Go2Env(num_envs=4, seed=1)
    td = env.reset()
    g = torch.Generator().manual_seed(0)
    for _ in range(10):
        td = env.step(td.set("action", 0.5 * torch.randn(4, J, generator=g)))["next"]
    s = env.physics_state()
    qpos, qvel = env.sim.qpos, env.sim.qvel
    torch.testing.assert_close(s["base_pos"], qpos[:, :3], rtol=0, atol=0)
    torch.testing.assert_close(s["height"][:, 0], qpos[:, 2], rtol=0, atol=0)
    torch.testing.assert_close(s["base_lin_vel"], qvel[:, :3], rtol=0, atol=0)
    body = rotate_inverse(s["base_quat"], s["base_lin_vel"])
    torch.testing.assert_close(s["base_lin_vel_body"], body)
    torch.testing.assert_close(td["privileged"][:, :3] / env.cfg.obs_scales.lin_vel, body)
    model = env.sim.models[0]
    cols = [sensor_slice(model, f"{j}_torque").start for j in go2.JOINT_NAMES]
    torch.testing.assert_close(s["joint_torque"], env.sim.sensordata[:, -1, cols])
    assert s["joint_torque"].abs().max() > 0.1  # the servos are working
    assert s["base_quat"].norm(dim=-1).sub(1).abs().max() < 1e-5


def test_after_an_auto_reset_it_is_the_new_episode():
    env = Go2Env(num_envs=2, seed=0, cfg=Go2EnvConfig(episode_length=3))
    td = env.reset()
    for _ in range(3):
        td, td = env.step_and_maybe_reset(td.set("action", torch.ones(2, J)))
    s = env.physics_state()
    torch.testing.assert_close(s["joint_pos"], torch.tensor(go2.HOME_POSE).expand(2, J))
    assert (s["joint_vel"] == 0).all() and (td["step_count"] == 0).all()


def test_terminate_above_joint_speed_ends_exactly_the_fast_envs():
    limit = 4.0
    capped = Go2Env(num_envs=16, seed=2, cfg=Go2EnvConfig(terminate_above_joint_speed=limit))
    free = Go2Env(num_envs=16, seed=2)
    ta, tb = capped.reset(), free.reset()
    g = torch.Generator().manual_seed(0)
    seen_fast = False
    for _ in range(4):
        action = 2.0 * torch.randn(16, J, generator=g)
        ta = capped.step(ta.set("action", action))["next"]
        tb = free.step(tb.set("action", action.clone()))["next"]
        fast = free.physics_state()["joint_vel"].abs().amax(-1, keepdim=True) > limit
        seen_fast |= bool(fast.any())
        assert torch.equal(ta["terminated"], tb["terminated"] | fast)
        if bool(ta["done"].any()):
            break
    assert seen_fast
    assert Go2EnvConfig().terminate_above_joint_speed is None


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), "abc"])
def test_terminate_above_joint_speed_rejects_bad_values(bad):
    with pytest.raises((ValueError, TypeError), match="terminate_above_joint_speed"):
        Go2EnvConfig(terminate_above_joint_speed=bad)
