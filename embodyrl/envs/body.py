"""The embodiment: the physical parameters that make one env's robot differ from another's,
the nominal Go2's values, and the one validator of those values (bounds in
docs/embodiment.md).
"""

from __future__ import annotations

import math

import torch
from tensordict import tensorclass

from embodyrl.envs.checks import check_tensor_range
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
    def go2(
        cls, num_envs: int, friction: float = 1.0, device: str | torch.device = "cpu"
    ) -> Embodiment:
        """The nominal Unitree Go2 repeated for ``num_envs`` envs, on ``device``."""
        n = num_envs
        one = {k: v.to(device).expand(n, *v.shape).clone() for k, v in GO2_NOMINAL.items()}
        one["friction"] = torch.full((n,), float(friction), device=device)
        return cls(**one, batch_size=[n])


#: The nominal Go2's value of every field, for one env (no batch dimension): the one place
#: the nominal tensors are built.
GO2_NOMINAL: dict[str, torch.Tensor] = {
    "trunk_mass": torch.tensor(go2.TRUNK_MASS),
    "joint_range": torch.tensor(go2.JOINT_RANGES),
    "nominal": torch.tensor(go2.HOME_POSE),
    "torque_limit": torch.tensor(go2.TORQUE_LIMITS),
    "velocity_limit": torch.full((go2.NUM_JOINTS,), go2.VELOCITY_LIMIT),
    "kp": torch.full((go2.NUM_JOINTS,), go2.KP),
    "kd": torch.full((go2.NUM_JOINTS,), go2.KD),
    "friction": torch.tensor(1.0),
    "gravity": torch.tensor([0.0, 0.0, -9.81]),
}

FIELDS: tuple[str, ...] = tuple(GO2_NOMINAL)

_TOL = 1e-5  # rad: float32 rounding of ranges computed from the mechanical ones

#: Allowed (low, high) per field: generous (well beyond the paper's randomisation), but
#: inside what the simulator integrates meaningfully. Joint ranges and nominal positions are
#: checked against the joint's mechanical range instead; torque limits as multiples of the
#: nominal ones.
FIELD_BOUNDS: dict[str, tuple[float, float]] = {
    "trunk_mass": (1.0, 50.0),  # kg; nominal 6.921, the paper adds at most 7
    "torque_limit": (1e-3, 5.0),  # x the nominal limit (23.7 / 45.43 N m)
    "velocity_limit": (1e-3, 100.0),  # rad/s; nominal 30
    "kp": (0.0, 200.0),  # N m / rad; nominal 20
    "kd": (0.0, 10.0),  # N m s / rad; nominal 0.5
    "friction": (0.0, 5.0),  # nominal 1, randomised over 0.05-2
    "gravity": (-30.0, 30.0),  # m/s^2 per component; nominal (0, 0, -9.81)
}

#: Largest trunk kick per world-frame component (m/s): a hard shove; beyond, a throw.
MAX_PUSH = 5.0
#: Largest initial roll or pitch (rad): any orientation is a valid start (upside down
#: included, for fall tests); beyond +-pi the angle is a mistake.
MAX_START_TILT = math.pi + 1e-5  # (float32 pi rounds up)


def check_field(name: str, value: torch.Tensor) -> None:
    """Raise ``ValueError`` when ``value`` is no meaningful value of embodiment field ``name``
    (message: the field, the bad value, the allowed range)."""
    if name not in GO2_NOMINAL:
        raise ValueError(f"unknown embodiment field {name!r}; known: {list(FIELDS)}")
    value = torch.as_tensor(value, dtype=torch.float32).cpu()  # checked against CPU bounds
    where = f"embodiment field {name!r}"
    if name in ("joint_range", "nominal"):
        mech = GO2_NOMINAL["joint_range"]
        lo, hi = mech[:, 0] - _TOL, mech[:, 1] + _TOL
        check_tensor_range(where, value, -10.0, 10.0)  # finite, and not absurd
        if name == "joint_range" and bool((value[..., 0] > value[..., 1]).any()):
            raise ValueError(f"{where} has low > high for some joint")
        low, high = (value[..., 0], value[..., 1]) if name == "joint_range" else (value, value)
        below, above = low < lo, high > hi
        bad = (below | above).nonzero()
        if len(bad):
            at = tuple(bad[0].tolist())
            got, j = (low if below[at] else high)[at].item(), at[-1]
            raise ValueError(
                f"{where}: {got:.4f} rad for joint {go2.JOINT_NAMES[j]} lies outside its "
                f"mechanical range [{mech[j, 0].item():.4f}, {mech[j, 1].item():.4f}] rad"
            )
        return
    low, high = FIELD_BOUNDS[name]
    if name == "torque_limit":
        ratio = value / GO2_NOMINAL[name]
        check_tensor_range(f"{where} (as a multiple of the nominal limit)", ratio, low, high)
    else:
        check_tensor_range(where, value, low, high)


def scaled_joint_range(
    full_range: torch.Tensor, home: torch.Tensor, scale: torch.Tensor
) -> torch.Tensor:
    """Shrink joint ranges toward the home pose: lim' = f * lim + (1 - f) * q_home.

    ``scale`` f in [0, 1] broadcasts against ``home`` ([..., J]); f = 1 keeps the intact
    joint, f = 0 locks it at ``home``.
    """
    f = scale.unsqueeze(-1)
    return f * full_range + (1.0 - f) * home.unsqueeze(-1)


__all__ = [
    "FIELDS",
    "FIELD_BOUNDS",
    "GO2_NOMINAL",
    "Embodiment",
    "check_field",
    "scaled_joint_range",
]
