"""The noise-free physical state of every env, read from the simulator backend."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from embodyrl.envs.kinematics import rotate_inverse
from embodyrl.sim import SimBackend


def physics_state(sim: SimBackend, torque_cols: torch.Tensor, batch_size: torch.Size) -> TensorDict:
    """``base_pos`` [N, 3] world (m), ``base_quat`` [N, 4] (w, x, y, z), ``base_lin_vel``
    [N, 3] world (m/s), ``base_lin_vel_body`` [N, 3], ``base_ang_vel`` [N, 3] body frame
    (rad/s), ``joint_pos``/``joint_vel`` [N, J] (rad, rad/s), ``joint_torque`` [N, J] (N m, the
    last substep's actuator force; 0 right after a reset), ``height`` [N, 1] (m)."""
    qpos, qvel = sim.qpos, sim.qvel
    quat = qpos[:, 3:7]
    return TensorDict(
        {
            "base_pos": qpos[:, :3],
            "base_quat": quat,
            "base_lin_vel": qvel[:, :3],
            "base_lin_vel_body": rotate_inverse(quat, qvel[:, :3]),
            "base_ang_vel": qvel[:, 3:6],
            "joint_pos": qpos[:, 7:],
            "joint_vel": qvel[:, 6:],
            "joint_torque": sim.sensordata[:, -1, torque_cols],
            "height": qpos[:, 2:3],
        },
        batch_size=batch_size,
    )
