"""The policy's and the critic's observations from the env's kinematics: the one place the
observation scales (``ObservationScales``) are applied. Nothing else divides them back out:
physical quantities come from ``Go2Env.physics_state()``.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torchrl.data import Categorical, Composite, Unbounded

from embodyrl import keys
from embodyrl.envs.config import ObservationScales
from embodyrl.envs.description import BODY_DESC_DIM, JOINT_DESC_DIM

#: Per-joint state width: (q - q_nominal) x joint_pos, qdot x joint_vel, previous action.
JOINT_STATE_DIM = 3
#: The previous action's column in the joint state.
PREV_ACTION_COLUMN = 2
#: Body state width: angular velocity (3) x ang_vel, command (3) x command, gravity (3).
BODY_STATE_DIM = 9
#: Privileged width: body-frame linear velocity (3) x lin_vel, height (1), foot contacts (4).
PRIVILEGED_DIM = 8
#: Optional privileged heading drift (``privileged_heading``): sin e, 1 - cos e (0 at e = 0).
PRIVILEGED_HEADING_DIM = 2


def joint_state(
    kin: dict[str, torch.Tensor],
    nominal: torch.Tensor,
    prev_action: torch.Tensor,
    scales: ObservationScales,
) -> torch.Tensor:
    """[N, J, JOINT_STATE_DIM]."""
    return torch.stack(
        [(kin["q"] - nominal) * scales.joint_pos, kin["qdot"] * scales.joint_vel, prev_action],
        dim=-1,
    )


def body_state(
    kin: dict[str, torch.Tensor],
    command: torch.Tensor,
    command_scale: torch.Tensor,
    scales: ObservationScales,
) -> torch.Tensor:
    """[N, BODY_STATE_DIM]."""
    return torch.cat(
        [kin["ang_vel"] * scales.ang_vel, command * command_scale, kin["projected_gravity"]],
        dim=-1,
    )


def privileged(
    kin: dict[str, torch.Tensor],
    foot_contact: torch.Tensor,
    scales: ObservationScales,
    heading_error: torch.Tensor | None = None,
) -> torch.Tensor:
    """[N, PRIVILEGED_DIM (+ PRIVILEGED_HEADING_DIM with ``heading_error``)] (noise-free: the
    critic's truth)."""
    parts = [
        kin["lin_vel"] * scales.lin_vel,
        kin["height"].unsqueeze(-1),
        foot_contact.to(torch.float32),
    ]
    if heading_error is not None:
        parts += [heading_error.sin().unsqueeze(-1), (1.0 - heading_error.cos()).unsqueeze(-1)]
    return torch.cat(parts, dim=-1)


def observation_spec(
    n: int, j: int, f: int, reward_terms: Iterable[str], privileged_heading: bool = False
) -> Composite:
    """The env's observation spec for ``n`` envs, ``j`` joints, ``f`` feet (docs/interfaces.md);
    ``privileged_heading`` widens ``privileged`` by the heading drift."""
    privileged_dim = PRIVILEGED_DIM + (PRIVILEGED_HEADING_DIM if privileged_heading else 0)
    vec = lambda *shape: Unbounded(shape=(n, *shape), dtype=torch.float32)  # noqa: E731
    return Composite(
        {
            keys.EMBODIMENT: Composite(
                {
                    keys.JOINT_DESCRIPTION[1]: vec(j, JOINT_DESC_DIM),
                    keys.BODY_DESCRIPTION[1]: vec(BODY_DESC_DIM),
                },
                shape=(n,),
            ),
            keys.JOINT_STATE: vec(j, JOINT_STATE_DIM),
            keys.BODY_STATE: vec(BODY_STATE_DIM),
            keys.PRIVILEGED: vec(privileged_dim),
            keys.COMMAND: vec(3),
            keys.FOOT_CONTACT: Categorical(2, shape=(n, f), dtype=torch.bool),
            keys.STEP_COUNT: Unbounded(shape=(n, 1), dtype=torch.long),
            keys.BLOWUP: Categorical(2, shape=(n, 1), dtype=torch.bool),
            keys.REWARD_TERMS: Composite({k: vec(1) for k in reward_terms}, shape=(n,)),
        },
        shape=(n,),
    )
