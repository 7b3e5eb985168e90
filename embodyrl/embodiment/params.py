"""The embodiment: the physical parameters that make one env's robot differ from another's."""

from __future__ import annotations

import torch
from tensordict import tensorclass

from embodyrl.robots.go2 import constants as go2


@tensorclass
class Embodiment:
    """Per-env physical parameters, batch [N]; J joints in the robot's canonical order.

    Attributes:
        trunk_mass: trunk mass including any payload (kg), [N].
        joint_range: allowed joint range (lo, hi) (rad), [N, J, 2].
        nominal: nominal joint position the policy's actions are relative to (rad), [N, J].
        torque_limit: symmetric actuator torque limit (N m), [N, J].
        velocity_limit: joint velocity limit (rad/s), [N, J].
        kp, kd: PD gains of the position servos, [N, J].
        friction: floor sliding friction coefficient, [N].
        gravity: gravity vector (m/s^2), [N, 3].
    """

    trunk_mass: torch.Tensor
    joint_range: torch.Tensor
    nominal: torch.Tensor
    torque_limit: torch.Tensor
    velocity_limit: torch.Tensor
    kp: torch.Tensor
    kd: torch.Tensor
    friction: torch.Tensor
    gravity: torch.Tensor

    @classmethod
    def go2(cls, num_envs: int, friction: float = 1.0) -> Embodiment:
        """The nominal Unitree Go2 repeated for ``num_envs`` envs."""
        n, j = num_envs, go2.NUM_JOINTS

        def rep(values, *shape):
            return torch.tensor(values, dtype=torch.float32).expand(n, *shape).clone()

        return cls(
            trunk_mass=torch.full((n,), go2.TRUNK_MASS),
            joint_range=rep(go2.JOINT_RANGES, j, 2),
            nominal=rep(go2.HOME_POSE, j),
            torque_limit=rep(go2.TORQUE_LIMITS, j),
            velocity_limit=torch.full((n, j), go2.VELOCITY_LIMIT),
            kp=torch.full((n, j), go2.KP),
            kd=torch.full((n, j), go2.KD),
            friction=torch.full((n,), float(friction)),
            gravity=torch.tensor([0.0, 0.0, -9.81]).expand(n, 3).clone(),
            batch_size=[n],
        )


def scaled_joint_range(
    full_range: torch.Tensor, home: torch.Tensor, scale: torch.Tensor
) -> torch.Tensor:
    """Shrink joint ranges toward the home pose: lim' = f * lim + (1 - f) * q_home.

    ``scale`` f in [0, 1] broadcasts against ``home`` ([..., J]); f = 1 keeps the intact
    joint, f = 0 locks it at ``home``.
    """
    f = scale.unsqueeze(-1)
    return f * full_range + (1.0 - f) * home.unsqueeze(-1)
