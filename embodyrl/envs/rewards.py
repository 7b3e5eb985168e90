"""Reward terms: one small function per term, each returning an unweighted value [N].

Scales live in :class:`~embodyrl.envs.config.RewardConfig`; :func:`compute_rewards` weights
every term by ``scale * dt`` and returns the per-term values for logging alongside the total.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import torch

from embodyrl.envs.config import RewardConfig


@dataclass
class StepState:
    """What the reward terms may look at after one control step (all batch [N])."""

    lin_vel: torch.Tensor  # trunk linear velocity, body frame [N, 3]
    ang_vel: torch.Tensor  # trunk angular velocity, body frame [N, 3]
    projected_gravity: torch.Tensor  # unit gravity direction in the body frame [N, 3]
    height: torch.Tensor  # trunk height [N]
    command: torch.Tensor  # (vx, vy, yaw rate) [N, 3]
    q: torch.Tensor  # joint positions [N, J]
    qdot: torch.Tensor  # joint velocities [N, J]
    torque: torch.Tensor  # actuator torques [N, J]
    nominal: torch.Tensor  # nominal joint positions [N, J]
    joint_range: torch.Tensor  # [N, J, 2]
    torque_limit: torch.Tensor  # [N, J]
    velocity_limit: torch.Tensor  # [N, J]
    action: torch.Tensor  # this step's (clipped) action [N, J]
    prev_action: torch.Tensor  # last step's action [N, J]
    first_contact: torch.Tensor  # bool, foot touched down this step [N, F]
    air_time: torch.Tensor  # time each foot spent in the air before this step's touchdown [N, F]
    heading_error: torch.Tensor  # yaw minus the heading the yaw-rate command implies, wrapped [N]


def _zero_command(s: StepState) -> torch.Tensor:
    return s.command.abs().sum(-1) == 0


def tracking_xy(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    err = (s.command[:, :2] - s.lin_vel[:, :2]).square().sum(-1)
    return torch.exp(-err / cfg.tracking_sigma)


def tracking_yaw(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    err = (s.command[:, 2] - s.ang_vel[:, 2]).square()
    return torch.exp(-err / cfg.tracking_sigma)


def heading(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    """World-frame heading kept: exp(-e^2 / ``heading_sigma``), e the drift from the heading
    the yaw-rate command integrates to since the command was issued. Body-frame yaw-rate
    tracking forgives a slow, steady turn (circling on a locked leg, 0.02 rad/s of bias that
    adds up to 25 deg in 20 s); this term does not."""
    return torch.exp(-s.heading_error.square() / cfg.heading_sigma)


def heading_drift(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    """|e| (rad), the same drift as ``heading``, for a negative scale: its gradient does not
    vanish far from the target, so a circling robot is still pulled back (``heading``'s kernel
    is ~0 beyond 0.5 rad)."""
    return s.heading_error.abs()


def pitch_roll(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    """Squared tilt angle of the trunk (roll^2 + pitch^2 for small angles)."""
    return torch.acos((-s.projected_gravity[:, 2]).clamp(-1.0, 1.0)).square()


def base_height(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    return (s.height - cfg.base_height_target).square()


def base_z_velocity(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    return s.lin_vel[:, 2].square()


def air_time(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    """Sum over feet touching down now of (air time - target); zero for a zero command."""
    gain = ((s.air_time - cfg.air_time_target) * s.first_contact).sum(-1)
    return gain.masked_fill(_zero_command(s), 0.0)


def stand_still(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    dev = (s.q - s.nominal).square().mean(-1)
    return dev * _zero_command(s)


def joint_limit(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    """Mean violation of the soft limits (the central ``soft_limit_fraction`` of the range)."""
    lo, hi = s.joint_range.unbind(-1)
    mid, half = 0.5 * (lo + hi), 0.5 * cfg.soft_limit_fraction * (hi - lo)
    violation = (s.q - (mid + half)).clamp(min=0) + ((mid - half) - s.q).clamp(min=0)
    return violation.mean(-1)


def joint_torque_limit(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    excess = s.torque.abs() - cfg.soft_limit_fraction * s.torque_limit
    return excess.clamp(min=0).mean(-1)


def joint_velocity_limit(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    excess = s.qdot.abs() - cfg.soft_limit_fraction * s.velocity_limit
    return excess.clamp(min=0).mean(-1)


def hardware_joint_speed(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    """Mean squared excess of |qdot| over ``hardware_speed_soft`` x the hardware limit."""
    excess = s.qdot.abs() - cfg.hardware_speed_soft * cfg.hardware_speed_limit
    return excess.clamp(min=0).square().mean(-1)


def action_rate(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    return (s.action - s.prev_action).square().sum(-1)


def torques(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    return s.torque.square().sum(-1)


def roll_pitch_rate(s: StepState, cfg: RewardConfig) -> torch.Tensor:
    return s.ang_vel[:, :2].square().sum(-1)


RewardTerm = Callable[[StepState, RewardConfig], torch.Tensor]

REWARD_TERMS: dict[str, RewardTerm] = {
    f.__name__: f
    for f in (
        tracking_xy,
        tracking_yaw,
        pitch_roll,
        base_height,
        base_z_velocity,
        air_time,
        stand_still,
        joint_limit,
        joint_torque_limit,
        joint_velocity_limit,
        action_rate,
        torques,
        roll_pitch_rate,
        hardware_joint_speed,
        heading,
        heading_drift,
    )
}


def check_reward_config(cfg: RewardConfig) -> None:
    """Fail early on a scale for a term that does not exist."""
    unknown = sorted(set(cfg.scales) - set(REWARD_TERMS))
    if unknown:
        raise ValueError(f"unknown reward terms {unknown}; known terms: {sorted(REWARD_TERMS)}")


def compute_rewards(
    s: StepState, cfg: RewardConfig, dt: float, penalty_scale: torch.Tensor | None = None
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Total reward [N] and the weighted value of every active term.

    ``penalty_scale`` [N] (e.g. from a curriculum) multiplies the negative-scale terms.
    """
    terms: dict[str, torch.Tensor] = {}
    total = torch.zeros_like(s.height)
    for name, scale in cfg.scales.items():
        if scale == 0.0:
            continue
        value = REWARD_TERMS[name](s, cfg) * (scale * dt)
        if scale < 0 and penalty_scale is not None:
            value = value * penalty_scale
        terms[name] = value
        total = total + value
    if cfg.clip_at_zero:
        total = total.clamp(min=0.0)
    return total, terms


def unweighted_terms(
    terms: Mapping[str, torch.Tensor],
    cfg: RewardConfig,
    dt: float,
    penalty_scale: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """The raw value of every term in ``terms`` (as :func:`compute_rewards` returns them, or
    the env's ``("reward_terms", name)`` entries): each divided by ``scale * dt`` and, for the
    negative terms, by ``penalty_scale`` when given (shaped to broadcast against the terms).

    The one place weights are undone: training and evaluation logs call this.
    """
    out: dict[str, torch.Tensor] = {}
    for name, value in terms.items():
        scale = cfg.scales.get(name, 0.0)
        if name not in REWARD_TERMS or scale == 0.0:
            raise ValueError(f"{name!r} is not an active reward term; active: {active(cfg)}")
        raw = value / (scale * dt)
        if scale < 0 and penalty_scale is not None:
            raw = raw / penalty_scale
        out[name] = raw
    return out


def active(cfg: RewardConfig) -> list[str]:
    """Names of the terms with a non-zero scale, in config order."""
    return [k for k, v in cfg.scales.items() if v != 0.0]
