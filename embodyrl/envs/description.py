"""The observed embodiment description: what the policy and the adapter see of the body.

Per joint (``JOINT_DESC_DIM`` = 13 values, the paper's list):
  0-2   joint anchor position in the trunk frame / ``ANCHOR_SCALE``     (fixed)
  3-5   joint axis in the trunk frame (unit vector)                    (fixed)
  6     nominal position / pi                                          (adaptable)
  7     torque limit / ``TORQUE_SCALE``                                (adaptable)
  8     velocity limit / ``VELOCITY_SCALE``
  9     Kp / ``KP_SCALE``
  10    Kd / ``KD_SCALE``
  11-12 joint range min, max / pi                                      (adaptable)
Body (``BODY_DESC_DIM`` = 1): (trunk mass - nominal trunk mass) / ``MASS_SCALE``.

The normalisers are chosen for the Go2 so that every randomised quantity moves by O(0.1-1)
over its range (cross-robot normalisers such as torque / 500 would squash a 50-150 %
motor-strength change into the third decimal). The adapter's explicit targets are the
columns marked adaptable plus the body description, in these same units (``columns`` of the
adapter may add the PD gains, which the randomisation also moves: ``ESTIMABLE_COLUMNS``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import torch

from embodyrl.envs.body import Embodiment
from embodyrl.robots.go2 import constants as go2

ANCHOR_SCALE = 0.3
TORQUE_SCALE = 50.0
VELOCITY_SCALE = 30.0
KP_SCALE = 20.0
KD_SCALE = 0.5
MASS_SCALE = 5.0

#: Names of the joint description's columns, in order (the layout above).
JOINT_COLUMNS: tuple[str, ...] = (
    *(f"anchor_{a}" for a in "xyz"),
    *(f"axis_{a}" for a in "xyz"),
    "nominal",
    "torque_limit",
    "velocity_limit",
    "kp",
    "kd",
    "range_min",
    "range_max",
)
JOINT_DESC_DIM = len(JOINT_COLUMNS)
BODY_DESC_DIM = 1

#: Columns of the joint description the paper's explicit adapter predicts, in its output
#: order (the one definition; the adapter's default ``columns``).
ADAPTABLE_COLUMNS: dict[str, int] = {
    k: JOINT_COLUMNS.index(k) for k in ("nominal", "torque_limit", "range_min", "range_max")
}

#: Every column the embodiment randomisation moves (the adaptable ones and the PD gains): what
#: a dataset stores as targets and what an explicit adapter may be asked to estimate.
ESTIMABLE_COLUMNS: dict[str, int] = {
    k: JOINT_COLUMNS.index(k)
    for k in ("nominal", "torque_limit", "kp", "kd", "range_min", "range_max")
}


def check_columns(columns, what: str = "columns") -> tuple[str, ...]:
    """``columns`` as a tuple of distinct ``ESTIMABLE_COLUMNS`` names, or a ``ValueError``
    naming the bad value and what is allowed."""
    names = (columns,) if isinstance(columns, str) else tuple(columns)
    bad = [c for c in names if c not in ESTIMABLE_COLUMNS]
    if bad or not names or len(set(names)) != len(names):
        raise ValueError(
            f"{what}={list(names)}: need distinct names from {list(ESTIMABLE_COLUMNS)}"
            + (f" ({bad} unknown)" if bad else "")
        )
    return names


def column_indices(columns) -> list[int]:
    """Indices into the joint description of the (checked) column names ``columns``."""
    return [JOINT_COLUMNS.index(c) for c in check_columns(columns)]


def joint_structure(model: mujoco.MjModel) -> torch.Tensor:
    """Fixed per-joint descriptors [J, 6]: anchor position (scaled) and axis, trunk frame.

    Read from the model at ``qpos0`` with the free base reset to the origin, so the values
    are independent of where the robot stands.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    mujoco.mj_kinematics(model, data)
    joints = model.actuator_trnid[:, 0]
    anchor = data.xanchor[joints] / ANCHOR_SCALE
    axis = data.xaxis[joints]
    return torch.from_numpy(np.concatenate([anchor, axis], axis=1).astype(np.float32))


def describe(body: Embodiment, structure: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Joint description [N, J, 13] and body description [N, 1] of ``body``."""
    n = body.batch_size[0]
    fixed = structure.to(body.kp.device).expand(n, -1, -1)
    joint = torch.cat(
        [
            fixed,
            (body.nominal / math.pi).unsqueeze(-1),
            (body.torque_limit / TORQUE_SCALE).unsqueeze(-1),
            (body.velocity_limit / VELOCITY_SCALE).unsqueeze(-1),
            (body.kp / KP_SCALE).unsqueeze(-1),
            (body.kd / KD_SCALE).unsqueeze(-1),
            body.joint_range / math.pi,
        ],
        dim=-1,
    )
    mass = ((body.trunk_mass - go2.TRUNK_MASS) / MASS_SCALE).unsqueeze(-1)
    return joint, mass
