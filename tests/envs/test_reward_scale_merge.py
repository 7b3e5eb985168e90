"""A partial ``rewards.scales`` mapping changes only the terms it names; the rest keep
their defaults (a term is switched off by an explicit 0.0), and unknown names are refused."""

from __future__ import annotations

import pytest

from embodyrl.config_utils import dataclass_from_dict
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.config import DEFAULT_REWARD_SCALES, RewardConfig
from embodyrl.envs.rewards import REWARD_TERMS, active


def test_defaults_name_every_reward_term():
    assert list(RewardConfig().scales) == list(DEFAULT_REWARD_SCALES)
    assert set(DEFAULT_REWARD_SCALES) == set(REWARD_TERMS)


def test_partial_scales_merge_into_the_defaults():
    scales = RewardConfig(scales={"hardware_joint_speed": -2.0}).scales
    assert scales == {**DEFAULT_REWARD_SCALES, "hardware_joint_speed": -2.0}
    assert list(scales) == list(DEFAULT_REWARD_SCALES)  # the defaults' order
    assert "tracking_xy" in active(RewardConfig(scales={"hardware_joint_speed": -2.0}))


def test_zero_switches_only_the_named_term_off():
    cfg = RewardConfig(scales={"torques": 0.0, "tracking_yaw": 1.5})
    on = active(cfg)
    assert "torques" not in on and cfg.scales["tracking_yaw"] == 1.5
    assert set(on) == {k for k, v in DEFAULT_REWARD_SCALES.items() if v != 0.0} - {"torques"}


def test_a_full_mapping_is_kept_exactly_as_given():
    given = dict(reversed(list(DEFAULT_REWARD_SCALES.items())))
    given["tracking_xy"] = 3.0
    scales = RewardConfig(scales=given).scales
    assert scales == given and list(scales) == list(given)  # order: the summation order


def test_partial_scales_from_a_config_mapping_merge_too():
    """The path recipes take: a YAML / Hydra mapping through ``dataclass_from_dict``."""
    cfg = dataclass_from_dict(Go2EnvConfig, {"rewards": {"scales": {"hardware_joint_speed": -2.0}}})
    assert cfg.rewards.scales == {**DEFAULT_REWARD_SCALES, "hardware_joint_speed": -2.0}
    env = Go2Env(1, seed=0, cfg=cfg, nthread=1)
    assert ("reward_terms", "hardware_joint_speed") in env.observation_spec.keys(True)
    assert ("reward_terms", "tracking_xy") in env.observation_spec.keys(True)


def test_unknown_term_in_a_partial_mapping_is_refused_naming_it():
    cfg = dataclass_from_dict(Go2EnvConfig, {"rewards": {"scales": {"feet_dance": -1.0}}})
    with pytest.raises(ValueError, match="feet_dance.*known terms"):
        Go2Env(1, seed=0, cfg=cfg, nthread=1)


def test_scales_must_be_a_mapping():
    with pytest.raises(TypeError, match="rewards.scales must be a mapping"):
        RewardConfig(scales=[("tracking_xy", 2.0)])
