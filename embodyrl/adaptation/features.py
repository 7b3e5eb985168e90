"""The adapter's per-joint, per-step input features: only what a real Go2 measures.

Every feature is read from the policy observations ``"joint_state"`` and ``"body_state"``
(which carry the sensor noise when it is on), never from ``"privileged"``, ``"embodiment"``
or the physics truth. Per joint ``j`` and step ``t`` (``FEATURE_NAMES`` order):

  0 ``joint_pos``       (q - q_nominal) x joint_pos scale           joint_state[..., 0]
  1 ``joint_vel``       qdot x joint_vel scale                      joint_state[..., 1]
  2 ``prev_action``     the action applied before this observation  joint_state[..., 2]
  3 ``tracking_error``  action_scale * prev_action - (q - q_nominal), rad: how far the PD
                        target was from where the joint got (large where a joint range or a
                        torque limit stops it)
  4-5 ``gravity_x/y``   projected gravity x, y (trunk pitch and roll), broadcast to joints
  6-7 ``ang_vel_x/y``   trunk roll and pitch rate x ang_vel scale, broadcast to joints

The trunk signals carry the payload (sag, pitch) and the asymmetry of a restricted leg.
"""

from __future__ import annotations

import torch

FEATURE_NAMES: tuple[str, ...] = (
    "joint_pos",
    "joint_vel",
    "prev_action",
    "tracking_error",
    "gravity_x",
    "gravity_y",
    "ang_vel_x",
    "ang_vel_y",
)
NUM_FEATURES = len(FEATURE_NAMES)

# Columns of ``"body_state"`` (docs/interfaces.md): ang_vel (0-2), command (3-5), gravity (6-8).
_ANG_VEL_XY = slice(0, 2)
_GRAVITY_XY = slice(6, 8)


def step_features(
    joint_state: torch.Tensor,
    body_state: torch.Tensor,
    action_scale: float,
    joint_pos_scale: float = 1.0,
) -> torch.Tensor:
    """``[..., J, 3]`` joint state and ``[..., 9]`` body state -> ``[..., J, 8]`` features."""
    if joint_state.shape[-1] != 3 or body_state.shape[-1] != 9:
        raise ValueError(
            f"expected joint_state [..., J, 3] and body_state [..., 9], got "
            f"{tuple(joint_state.shape)} and {tuple(body_state.shape)}"
        )
    q_rel = joint_state[..., 0] / joint_pos_scale
    error = action_scale * joint_state[..., 2] - q_rel
    trunk = torch.cat([body_state[..., _GRAVITY_XY], body_state[..., _ANG_VEL_XY]], dim=-1)
    trunk = trunk.unsqueeze(-2).expand(*joint_state.shape[:-1], trunk.shape[-1])
    return torch.cat([joint_state, error.unsqueeze(-1), trunk], dim=-1)
