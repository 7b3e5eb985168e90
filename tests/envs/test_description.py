"""The joint description's column layout: JOINT_COLUMNS (and the adapter's
ADAPTABLE_COLUMNS drawn from it) name exactly what ``describe`` puts in each column."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import math

import torch

from embodyrl.envs import Go2Env
from embodyrl.envs.description import (
    ADAPTABLE_COLUMNS,
    JOINT_COLUMNS,
    JOINT_DESC_DIM,
    KD_SCALE,
    KP_SCALE,
    TORQUE_SCALE,
    VELOCITY_SCALE,
)


def test_columns_hold_what_their_names_say():
    env = Go2Env(num_envs=2, seed=0)
    env.set_embodiment([1], kp=31.0, kd=0.7, torque_limit=11.0, velocity_limit=21.0)
    joint, _ = env.description()
    assert joint.shape[-1] == JOINT_DESC_DIM == len(JOINT_COLUMNS)
    col = {name: joint[1, :, i] for i, name in enumerate(JOINT_COLUMNS)}
    b = env.body
    torch.testing.assert_close(col["nominal"], b.nominal[1] / math.pi)
    torch.testing.assert_close(col["torque_limit"], b.torque_limit[1] / TORQUE_SCALE)
    torch.testing.assert_close(col["velocity_limit"], b.velocity_limit[1] / VELOCITY_SCALE)
    torch.testing.assert_close(col["kp"], b.kp[1] / KP_SCALE)
    torch.testing.assert_close(col["kd"], b.kd[1] / KD_SCALE)
    torch.testing.assert_close(col["range_min"], b.joint_range[1, :, 0] / math.pi)
    torch.testing.assert_close(col["range_max"], b.joint_range[1, :, 1] / math.pi)
    axis = torch.stack([col[f"axis_{a}"] for a in "xyz"], -1)
    torch.testing.assert_close(axis.norm(dim=-1), torch.ones(12))
    assert list(ADAPTABLE_COLUMNS) == ["nominal", "torque_limit", "range_min", "range_max"]
    assert [JOINT_COLUMNS[i] for i in ADAPTABLE_COLUMNS.values()] == list(ADAPTABLE_COLUMNS)
