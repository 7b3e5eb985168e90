"""One id-normalising helper for every method that takes env ids: int indices or a bool mask
of length N, anything else refused with a message naming it."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import numpy as np
import pytest
import torch

from embodyrl.envs import Go2Env
from embodyrl.envs.checks import env_ids
from embodyrl.robots.go2 import constants as go2

T, F = True, False


@pytest.mark.parametrize(
    ("ids", "expected"),
    [
        (None, [0, 1, 2, 3]),
        (2, [2]),
        ([3, 1], [3, 1]),
        (np.array([0, 2]), [0, 2]),
        (torch.tensor([1]), [1]),
        ([T, F, T, F], [0, 2]),
        (torch.tensor([F, F, F, T]), [3]),
        (np.array([F, T, F, F]), [1]),
        ([], []),
    ],
)
def test_accepted_forms(ids, expected):
    assert env_ids(ids, 4).tolist() == expected


@pytest.mark.parametrize(
    ("ids", "exc", "message"),
    [
        ([1.5], TypeError, r"integers or a bool mask, got torch.float\w* values \[1.5\]"),
        (["a"], TypeError, r"integers or a bool mask, got \['a'\]"),
        ("a", TypeError, "the string 'a'"),
        ([4], IndexError, r"in \[0, 4\), got \[4\]"),
        ([-1], IndexError, r"in \[0, 4\), got \[-1\]"),
        ([T, F, T], ValueError, r"one entry per env \(4\), got 3"),
        (True, TypeError, "a single bool"),
    ],
)
def test_refused_forms(ids, exc, message):
    with pytest.raises(exc, match=message):
        env_ids(ids, 4)


@pytest.fixture(scope="module")
def env4():
    return Go2Env(num_envs=4, seed=0)


def test_bool_mask_changes_exactly_the_masked_envs(env4):
    before = env4.body.trunk_mass.tolist()
    env4.set_embodiment(torch.tensor([T, F, T, F]), trunk_mass=8.0)
    assert env4.body.trunk_mass.tolist() == pytest.approx([8.0, before[1], 8.0, before[3]])
    assert env4.sim.env_model(1).body_mass[1] == pytest.approx(float(before[1]))
    env4.set_embodiment(None, trunk_mass=go2.TRUNK_MASS)


def test_push_with_a_bool_mask_kicks_only_that_env(env4):
    env4.reset()
    env4.push([F, F, F, T], [1.0, 0.0, 0.0])
    assert env4.physics_state()["base_lin_vel"][:, 0].tolist() == [0.0, 0.0, 0.0, 1.0]


def test_other_env_methods_share_the_helper(env4):
    env4.set_penalty_scale([F, T, F, F], 0.5)
    assert env4.penalty_scale().tolist() == [1.0, 0.5, 1.0, 1.0]
    env4.set_start_pose(np.array([2]), [0.0, 0.0, 1.0])
    assert env4.start_pose()[:, 2].tolist() == [0.0, 0.0, 1.0, 0.0]
    for method, args in (
        (env4.set_embodiment, {"trunk_mass": 8.0}),
        (env4.push, {"delta_v": [0.1, 0.0, 0.0]}),
        (env4.set_penalty_scale, {"scale": 0.5}),
        (env4.set_start_pose, {"roll_pitch_yaw": [0.0, 0.0, 0.0]}),
    ):
        with pytest.raises(TypeError, match="1.5"):
            method([1.5], **args)
        with pytest.raises(TypeError, match="'a'"):
            method(["a"], **args)
