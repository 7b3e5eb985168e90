"""Closed-loop locomotion metrics of a policy over the first episode of every env."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


def base_go2(env: EnvBase):
    """The ``Go2Env`` under any transforms."""
    return getattr(env, "base_env", env)


@torch.no_grad()
def evaluate_policy(
    env: EnvBase,
    policy: TensorDictModuleBase,
    num_steps: int | None = None,
    exploration: ExplorationType = ExplorationType.DETERMINISTIC,
) -> dict[str, float]:
    """Run ``policy`` for one episode per env (``num_steps`` defaults to the episode length).

    Returns means over envs of: ``return``, ``episode_length`` (steps), ``survival`` (the
    fraction that did not terminate: no fall, no trunk/hip/thigh contact), the unweighted
    ``tracking_xy`` and ``tracking_yaw`` terms (1 = perfect, averaged over the steps each env
    was alive), ``forward_speed`` (body-frame vx, m/s) and ``max_joint_speed`` (rad/s).
    """
    go2 = base_go2(env)
    cfg = go2.cfg
    steps = num_steps or cfg.episode_length
    n = go2.num_envs
    alive = torch.ones(n, dtype=torch.bool)
    fell = torch.zeros(n, dtype=torch.bool)
    totals = {k: torch.zeros(n) for k in ("return", "tracking_xy", "tracking_yaw", "speed")}
    length = torch.zeros(n)
    max_qdot = torch.zeros(n)
    scales = cfg.rewards.scales
    unweight = {k: 1.0 / (scales[k] * go2.dt) for k in ("tracking_xy", "tracking_yaw")}
    td = env.reset()
    with set_exploration_type(exploration):
        for _ in range(steps):
            td = policy(td)
            td, next_root = env.step_and_maybe_reset(td)
            nxt = td["next"]
            live = alive.float()
            totals["return"] += nxt["reward"].squeeze(-1) * live
            for key, factor in unweight.items():
                totals[key] += nxt["reward_terms", key].squeeze(-1) * factor * live
            totals["speed"] += nxt["privileged"][:, 0] / cfg.obs_scales.lin_vel * live
            qdot = nxt["joint_state"][..., 1].abs().amax(-1) / cfg.obs_scales.joint_vel
            max_qdot = torch.where(alive, torch.maximum(max_qdot, qdot), max_qdot)
            length += live
            fell |= alive & nxt["terminated"].squeeze(-1)
            alive &= ~nxt["done"].squeeze(-1)
            td = next_root
            if not bool(alive.any()):
                break
    per_step = length.clamp(min=1)
    return {
        "return": totals["return"].mean().item(),
        "episode_length": length.mean().item(),
        "survival": 1.0 - fell.float().mean().item(),
        "tracking_xy": (totals["tracking_xy"] / per_step).mean().item(),
        "tracking_yaw": (totals["tracking_yaw"] / per_step).mean().item(),
        "forward_speed": (totals["speed"] / per_step).mean().item(),
        "max_joint_speed": max_qdot.mean().item(),
    }
