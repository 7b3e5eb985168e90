"""Trial metrics of a rollout (:func:`~embodyrl.eval.rollout.run_trials`) and their summary.

Definitions (docs/evaluation.md): a trial *fails* at the first step where the robot falls
(the env's termination: tilt, height, trunk/hip/thigh contact), any joint exceeds the
failure rule's speed limit (the paper's 15 rad/s), or the physics blows up. The failing step
and every step after it count as zero in every per-step average (tracking, achieved
velocities, return, distance), and averages divide by the whole episode, so falling early
never flatters a number. Distance is world-frame progress along the commanded direction
(the command's body-frame direction turned by the start heading plus the commanded yaw so
far), the paper's hardware metric.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict

from embodyrl.envs import rewards
from embodyrl.envs.kinematics import wrap_angle, yaw_of
from embodyrl.eval.rollout import PROBE
from embodyrl.keys import BLOWUP, COMMAND, NEXT, REWARD, TERMINATED

Z95 = 1.959963984540054


@dataclass
class FailureRule:
    """When a trial counts as failed, besides a fall or a physics blow-up."""

    joint_speed_limit: float | None = 15.0  # rad/s, any joint (the Go2's hardware limit); None: off

    def __post_init__(self) -> None:
        limit = self.joint_speed_limit
        if limit is not None and not (isinstance(limit, int | float) and limit > 0):
            raise ValueError(f"failure.joint_speed_limit={limit!r} must be a number > 0 or null")


def _first_true(flags: torch.Tensor) -> torch.Tensor:
    """Index of the first True along the last dim [N, T] -> [N]; T where there is none."""
    t = flags.shape[-1]
    idx = torch.arange(t).expand_as(flags)
    return torch.where(flags, idx, torch.full_like(idx, t)).amin(-1)


def _progress(
    traj: TensorDict, counted: torch.Tensor, fail_step: torch.Tensor, dt: float
) -> dict[str, torch.Tensor]:
    """World-frame distance along the commanded path and the final heading error."""
    steps, start = traj["steps"], traj["start"]
    cmd = steps[COMMAND]
    pos = torch.cat([start["base_pos"].unsqueeze(1), steps[NEXT, PROBE, "base_pos"]], 1)
    delta = (pos[:, 1:] - pos[:, :-1])[..., :2]
    yaw0 = yaw_of(start["base_quat"])
    turned = torch.cumsum(cmd[..., 2] * dt, dim=1)  # commanded heading change after each step
    heading = yaw0.unsqueeze(1) + turned - 0.5 * cmd[..., 2] * dt  # mid-step heading
    v = cmd[..., :2]
    speed = v.norm(dim=-1)
    unit = v / speed.clamp(min=1e-9).unsqueeze(-1)
    c, s = heading.cos(), heading.sin()
    direction = torch.stack(
        [c * unit[..., 0] - s * unit[..., 1], s * unit[..., 0] + c * unit[..., 1]], -1
    )
    along = (delta * direction).sum(-1) * counted
    last = (fail_step - 1).clamp(min=0).unsqueeze(1)
    yaw = yaw_of(steps[NEXT, PROBE, "base_quat"]).gather(1, last).squeeze(1)
    yaw_end = torch.where(fail_step > 0, yaw, yaw0)
    target = yaw0 + (cmd[..., 2] * dt * counted).sum(1)
    return {
        "distance_m": along.sum(1),
        "commanded_distance_m": speed.sum(1) * dt,
        "heading_deviation_rad": wrap_angle(yaw_end - target).abs(),
    }


def trial_metrics(
    traj: TensorDict,
    dt: float,
    reward_cfg: Any,
    rule: FailureRule | None = None,
) -> TensorDict:
    """Per-trial metrics [N] of the first episode in ``traj`` (all steps of it, T <= the
    episode length), plus ``joint_speed`` [N, T, J] (|qdot| up to and including the failing
    step, NaN after) for the speed distribution."""
    rule = rule or FailureRule()
    steps = traj["steps"]
    n, t = steps.batch_size
    truth = steps[NEXT, PROBE]
    qdot = truth["joint_vel"].abs()
    fell = steps[NEXT, TERMINATED].reshape(n, t)
    blowup = steps[NEXT, BLOWUP].reshape(n, t)
    over = torch.zeros_like(fell)
    if rule.joint_speed_limit is not None:
        over = qdot.amax(-1) > rule.joint_speed_limit
    fail_step = _first_true(fell | blowup | over)
    idx = torch.arange(t).expand(n, t)
    counted = (idx < fail_step.unsqueeze(1)).float()
    failed = fail_step < t
    at_fail = fail_step.clamp(max=t - 1).unsqueeze(1)

    def at_failure(flags: torch.Tensor) -> torch.Tensor:
        return failed & flags.gather(1, at_fail).squeeze(1)

    cmd = steps[COMMAND]
    v_body, w_body = truth["base_lin_vel_body"], truth["base_ang_vel"]
    flat = SimpleNamespace(
        command=cmd.reshape(-1, 3), lin_vel=v_body.reshape(-1, 3), ang_vel=w_body.reshape(-1, 3)
    )

    def episode_mean(x: torch.Tensor) -> torch.Tensor:
        return (x.reshape(n, t) * counted).sum(1) / t

    up_to_failure = (idx <= fail_step.unsqueeze(1)).unsqueeze(-1)
    out = {
        "failed": failed,
        "fail_step": fail_step,
        "fell": at_failure(fell),
        "overspeed": at_failure(over),
        "blowup": at_failure(blowup),
        "time_alive_s": fail_step.float() * dt,
        "return": (steps[NEXT, REWARD].reshape(n, t) * counted).sum(1),
        "tracking_xy": episode_mean(rewards.tracking_xy(flat, reward_cfg)),
        "tracking_yaw": episode_mean(rewards.tracking_yaw(flat, reward_cfg)),
        "cmd_vx": cmd[..., 0].mean(1),
        "cmd_vy": cmd[..., 1].mean(1),
        "cmd_yaw_rate": cmd[..., 2].mean(1),
        "vx": episode_mean(v_body[..., 0]),
        "vy": episode_mean(v_body[..., 1]),
        "yaw_rate": episode_mean(w_body[..., 2]),
        **_progress(traj, counted, fail_step, dt),
        "joint_speed": torch.where(up_to_failure, qdot, torch.full_like(qdot, math.nan)),
    }
    return TensorDict(out, batch_size=[n])


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default)."""
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    p = successes / trials
    denom = 1.0 + z * z / trials
    center = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return max(0.0, center - half), min(1.0, center + half)


def rate_text(rate: float, low: float, high: float, trials: int) -> str:
    """``0.93 [0.86, 0.97] (n=100)``: a rate with its 95 % interval and trial count."""
    return f"{rate:.2f} [{low:.2f}, {high:.2f}] (n={trials})"


def mean_interval(values: torch.Tensor, z: float = Z95) -> tuple[float, float, float]:
    """(mean, low, high): the normal-approximation 95 % interval of the mean."""
    v = values.double()
    mean = v.mean().item()
    if v.numel() < 2:
        return mean, mean, mean
    half = z * v.std().item() / math.sqrt(v.numel())
    return mean, mean - half, mean + half


def summarize(per_trial: TensorDict, dt: float) -> dict[str, Any]:
    """Condition-level numbers (plain floats, ``None`` where undefined) of per-trial metrics."""
    n, t = per_trial["joint_speed"].shape[:2]
    failed = per_trial["failed"]
    survived = int((~failed).sum())
    low, high = wilson_interval(survived, n)
    ret, ret_low, ret_high = mean_interval(per_trial["return"])
    speeds = per_trial["joint_speed"].numpy().reshape(-1)
    speeds = speeds[~np.isnan(speeds)]
    ttf = per_trial["time_alive_s"][failed]
    out: dict[str, Any] = {
        "trials": int(n),
        "episode_s": t * dt,
        "survival": survived / n,
        "survival_ci_low": low,
        "survival_ci_high": high,
        "fell": per_trial["fell"].float().mean().item(),
        "overspeed": per_trial["overspeed"].float().mean().item(),
        "blowup": per_trial["blowup"].float().mean().item(),
        "time_alive_s": per_trial["time_alive_s"].mean().item(),
        "time_to_failure_s": ttf.mean().item() if ttf.numel() else None,
        "return": ret,
        "return_ci_low": ret_low,
        "return_ci_high": ret_high,
    }
    for key in (
        "distance_m",
        "commanded_distance_m",
        "heading_deviation_rad",
        "tracking_xy",
        "tracking_yaw",
        "cmd_vx",
        "cmd_vy",
        "cmd_yaw_rate",
        "vx",
        "vy",
        "yaw_rate",
    ):
        out[key] = per_trial[key].double().mean().item()
    for key in ("distance_m", "heading_deviation_rad"):  # Oracle vs No Adaptation needs these
        _, out[f"{key}_ci_low"], out[f"{key}_ci_high"] = mean_interval(per_trial[key])
    out["progress_speed"] = out["distance_m"] / (t * dt)
    for name, q in (("joint_speed_p50", 50), ("joint_speed_p99", 99)):
        out[name] = float(np.percentile(speeds, q)) if speeds.size else None
    out["joint_speed_max"] = float(speeds.max()) if speeds.size else None
    return out


__all__ = [
    "FailureRule",
    "mean_interval",
    "summarize",
    "trial_metrics",
    "wilson_interval",
]
