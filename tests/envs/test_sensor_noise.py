"""Sensor noise: off leaves the observations exact, on adds the configured std to exactly the
four measured signals, from the env's seeded generator, and never reaches the truth."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import pytest
import torch

from embodyrl.config_utils import dataclass_from_dict
from embodyrl.envs import Go2Env, Go2EnvConfig, SensorNoiseConfig
from embodyrl.envs.kinematics import rotate_inverse
from embodyrl.robots.go2 import constants as go2

J = go2.NUM_JOINTS
GRAVITY = torch.tensor([0.0, 0.0, -1.0])


def noisy_cfg(**stds) -> Go2EnvConfig:
    return Go2EnvConfig(sensor_noise=SensorNoiseConfig(enabled=True, **stds))


def measurement_errors(env: Go2Env, steps: int, seed: int = 0) -> dict[str, torch.Tensor]:
    """Observed minus true value of each noisy signal, in physical units, over ``steps``."""
    s, g = env.cfg.obs_scales, torch.Generator().manual_seed(seed)
    errors: dict[str, list[torch.Tensor]] = {k: [] for k in ("q", "qdot", "ang_vel", "gravity")}
    td = env.reset()
    for i in range(steps + 1):
        truth = env.physics_state()
        nominal = env.body.nominal
        errors["q"].append(td["joint_state"][..., 0] / s.joint_pos + nominal - truth["joint_pos"])
        errors["qdot"].append(td["joint_state"][..., 1] / s.joint_vel - truth["joint_vel"])
        errors["ang_vel"].append(td["body_state"][:, :3] / s.ang_vel - truth["base_ang_vel"])
        gravity = rotate_inverse(truth["base_quat"], GRAVITY.expand(env.num_envs, 3))
        errors["gravity"].append(td["body_state"][:, 6:9] - gravity)
        if i < steps:
            action = 0.3 * torch.randn(env.num_envs, J, generator=g)
            td = env.step(td.set("action", action))["next"]
    return {k: torch.cat(v).flatten() for k, v in errors.items()}


def test_noise_is_off_by_default_and_observations_equal_the_truth():
    cfg = Go2EnvConfig()
    assert cfg.sensor_noise.enabled is False
    errors = measurement_errors(Go2Env(num_envs=4, seed=0, cfg=cfg), steps=5)
    for name, err in errors.items():
        assert err.abs().max() < 1e-5, name  # float32 rounding of the scale round trip only


def test_noise_off_is_bit_identical_whatever_the_stds():
    off = Go2EnvConfig(sensor_noise=SensorNoiseConfig(enabled=False, joint_pos=0.3, gravity=0.2))
    a, b = Go2Env(num_envs=3, seed=5), Go2Env(num_envs=3, seed=5, cfg=off)
    actions = torch.randn(6, 3, J, generator=torch.Generator().manual_seed(1))
    ta, tb = a.reset(), b.reset()
    for action in actions:
        ta = a.step(ta.set("action", action))["next"]
        tb = b.step(tb.set("action", action.clone()))["next"]
        for key in ("joint_state", "body_state", "privileged", "command", "reward"):
            assert torch.equal(ta[key], tb[key]), key


def test_noise_has_the_configured_std_on_each_signal():
    stds = {"joint_pos": 0.02, "joint_vel": 0.8, "ang_vel": 0.15, "gravity": 0.04}
    env = Go2Env(num_envs=128, seed=0, cfg=noisy_cfg(**stds))
    errors = measurement_errors(env, steps=3)
    for (name, std), err in zip(stds.items(), errors.values(), strict=True):
        assert abs(err.mean().item()) < 0.1 * std, name
        assert err.std().item() == pytest.approx(std, rel=0.08), name


def test_noise_never_reaches_privileged_or_physics_state():
    """A noisy env and a noise-free twin (same seed, same actions) hold bit-equal physics and
    privileged observations while their measured joint states differ."""
    noisy, clean = (Go2Env(num_envs=8, seed=0, cfg=c) for c in (noisy_cfg(), Go2EnvConfig()))
    tds = [env.reset() for env in (noisy, clean)]
    actions = 0.3 * torch.randn(3, 8, J, generator=torch.Generator().manual_seed(1))
    for action in actions:
        tds = [
            env.step(td.set("action", action))["next"]
            for env, td in zip((noisy, clean), tds, strict=True)
        ]
        assert torch.equal(noisy.sim.qpos, clean.sim.qpos)
        assert torch.equal(noisy.sim.qvel, clean.sim.qvel)
        assert torch.equal(tds[0]["privileged"], tds[1]["privileged"])
        assert not torch.equal(tds[0]["joint_state"], tds[1]["joint_state"])
    lin_vel = tds[0]["privileged"][:, :3] / noisy.cfg.obs_scales.lin_vel
    truth = noisy.physics_state()
    torch.testing.assert_close(lin_vel, truth["base_lin_vel_body"], rtol=1e-5, atol=1e-6)


def test_noise_is_reproducible_from_the_seed():
    def first_obs(seed):
        env = Go2Env(num_envs=4, seed=seed, cfg=noisy_cfg())
        td = env.reset()
        return env.step(td.set("action", torch.zeros(4, J)))["next"]["joint_state"]

    assert torch.equal(first_obs(3), first_obs(3))
    assert not torch.equal(first_obs(3), first_obs(4))


def test_noise_config_from_a_mapping_and_bad_settings():
    cfg = dataclass_from_dict(Go2EnvConfig, {"sensor_noise": {"enabled": True}}, "env")
    assert cfg.sensor_noise.enabled is True and cfg.sensor_noise.joint_pos == 0.01
    with pytest.raises(TypeError, match="enabled.*'no'"):
        SensorNoiseConfig(enabled="no")
    with pytest.raises(ValueError, match="joint_vel=-1"):
        SensorNoiseConfig(joint_vel=-1.0)
    with pytest.raises(ValueError, match=r"gravity=5.0.*\[0.0, 0.5\]"):
        SensorNoiseConfig(gravity=5.0)
