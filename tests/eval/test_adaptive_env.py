"""``make_adaptive_env``: the env is the policy's own (its training env config), the body is
the condition's with everything else nominal, the window is the adapter's, and estimates come
back in physical units beside the truth."""

from __future__ import annotations

import math

import pytest
import torch

from embodyrl.envs.description import TORQUE_SCALE
from embodyrl.eval.adaptive_env import (
    COLUMN_UNITS,
    JOINT_INDEX,
    make_adaptive_env,
    physical_columns,
    trunk_mass_kg,
)
from embodyrl.eval.rollout import base_go2
from embodyrl.keys import EST_BODY_DESCRIPTION, EST_JOINT_PARAMS, HISTORY
from embodyrl.robots.go2 import constants as go2
from tests.eval.test_adaptive_eval import POLICY, TINY, tiny_adapter


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """The nominal policy re-saved with a non-default training env config, and a tiny
    adapter (window 4) whose recorded feature scales match that env."""
    tmp = tmp_path_factory.mktemp("adaptive_env")
    state = torch.load(POLICY, map_location="cpu", weights_only=True)
    state["config"] = {**state["config"], "env": {"terminate_above_joint_speed": 15.0}}
    policy = tmp / "policy.pt"
    torch.save(state, policy)
    return policy, tiny_adapter(tmp / "adapter.pt")


@pytest.fixture(scope="module")
def setup(checkpoints):
    torch.manual_seed(0)
    return make_adaptive_env(*checkpoints, condition="fr_leg_0.1", num_envs=3, nthread=1)


def test_env_uses_the_policys_training_env_config(setup):
    assert base_go2(setup.env).cfg.terminate_above_joint_speed == 15.0


def test_the_condition_fixes_one_leg_and_leaves_the_rest_nominal(setup):
    fr, fl = JOINT_INDEX["FR_calf"], JOINT_INDEX["FL_calf"]
    low, high = go2.CALF_RANGE
    home = go2.HOME_POSE[fr]
    # FR at scale 0.1: the range shrinks toward the home pose by hand, 0.1*lim + 0.9*home
    assert setup.truth["range_min"][:, fr] == pytest.approx([0.1 * low + 0.9 * home] * 3, abs=1e-5)
    assert setup.truth["range_max"][:, fr] == pytest.approx([0.1 * high + 0.9 * home] * 3, abs=1e-5)
    assert setup.truth["range_min"][:, fl] == pytest.approx([low] * 3, abs=1e-5)
    assert setup.truth["trunk_mass"] == pytest.approx([go2.TRUNK_MASS] * 3, abs=1e-5)
    torques = setup.truth["torque_limit"][:, fr]
    assert torques == pytest.approx([go2.CALF_TORQUE_LIMIT] * 3, rel=1e-5)


def test_window_is_the_adapters_and_estimates_are_physical(setup):
    with torch.no_grad():
        td = setup.env.rollout(6, setup.actor, break_when_any_done=False)
    assert td.get(HISTORY).shape[-2] == TINY.window
    last = td[:, -1]
    est = setup.estimate(last)
    raw = last.get(EST_JOINT_PARAMS)
    assert set(est) == {"trunk_mass", *setup.columns}
    assert torch.allclose(est["range_max"], raw[..., 3] * math.pi)
    assert torch.allclose(est["torque_limit"], raw[..., 1] * TORQUE_SCALE)
    assert torch.allclose(est["trunk_mass"], trunk_mass_kg(last.get(EST_BODY_DESCRIPTION)))
    assert not est["trunk_mass"].requires_grad


def test_units_cover_every_estimable_column_and_bad_input_is_named(checkpoints, tmp_path):
    assert COLUMN_UNITS["range_min"] == ("rad", math.pi)
    with pytest.raises(ValueError, match="columns"):
        physical_columns(torch.zeros(2, 12, 3), ("nominal", "kp"))
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1, got 0"):
        make_adaptive_env(*checkpoints, num_envs=0)
    missing = tmp_path / "nope.pt"
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        make_adaptive_env(checkpoints[0], missing)
