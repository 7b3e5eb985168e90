"""Every env setting is checked where it is made (and again when the env is built), with a
message naming the key, the value and what is allowed."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import pytest

from embodyrl.config_utils import dataclass_from_dict
from embodyrl.envs import Go2Env, Go2EnvConfig


@pytest.mark.parametrize(
    ("overrides", "exc", "message"),
    [
        ({"episode_length": 0}, ValueError, "episode_length must be an integer >= 1, got 0"),
        ({"episode_length": "abc"}, ValueError, "episode_length.*'abc'"),
        ({"action_clip": -1.0}, ValueError, r"action_clip=-1.0 is outside the allowed range"),
        ({"floor_friction": 1e4}, ValueError, r"floor_friction=10000.0.*\[0.0, 5.0\]"),
        ({"fall_tilt_cos": 2.0}, ValueError, r"fall_tilt_cos.*\[-1.0, 1.0\]"),
        ({"commands": {"vx": [1.0, -1.0]}}, ValueError, r"commands.vx=\(1.0, -1.0\) is inverted"),
        ({"commands": {"vy": [0.0, 100.0]}}, ValueError, r"commands.vy\[1\]=100.0"),
        ({"commands": {"zero_prob": 1.5}}, ValueError, r"commands.zero_prob=1.5.*\[0.0, 1.0\]"),
        ({"commands": {"resample_prob": "often"}}, TypeError, "resample_prob must be a real"),
        ({"rewards": {"scales": {"tracking_xy": "big"}}}, TypeError, "scales.tracking_xy"),
        ({"rewards": {"hardware_speed_soft": 0.0}}, ValueError, "hardware_speed_soft=0.0"),
        ({"rewards": {"clip_at_zero": "no"}}, TypeError, "clip_at_zero must be true or false"),
        ({"obs_scales": {"joint_vel": 0.0}}, ValueError, "obs_scales.joint_vel=0.0"),
        ({"sensor_noise": {"enabled": "no"}}, TypeError, "sensor_noise.enabled.*'no'"),
        ({"terminate_above_joint_speed": -3.0}, ValueError, "terminate_above_joint_speed=-3.0"),
    ],
)
def test_bad_settings_are_refused_when_the_config_is_built(overrides, exc, message):
    with pytest.raises(exc, match=message):
        dataclass_from_dict(Go2EnvConfig, overrides, "env")


def test_settings_edited_after_construction_are_checked_by_the_env():
    cfg = Go2EnvConfig()
    cfg.commands.zero_prob = 2.0
    with pytest.raises(ValueError, match="commands.zero_prob=2.0"):
        Go2Env(num_envs=1, seed=0, cfg=cfg)


def test_defaults_pass():
    Go2EnvConfig().check()
