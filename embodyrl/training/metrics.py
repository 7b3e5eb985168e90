"""What a PPO iteration logs about its batch, and the blow-up escalation."""

from __future__ import annotations

import warnings

from tensordict import TensorDictBase

from embodyrl.training.config import BlowupConfig

__all__ = ["BlowupMonitor", "BlowupError", "batch_metrics"]


def batch_metrics(data: TensorDictBase, env) -> dict[str, float]:
    """Training statistics of one collected batch [N, T]."""
    nxt = data["next"]
    done = nxt["done"].squeeze(-1)
    out: dict[str, float] = {"train/reward": nxt["reward"].mean().item()}
    if bool(done.any()):
        out["train/episode_return"] = nxt["episode_reward"][done].mean().item()
        out["train/episode_length"] = nxt["step_count"][done].float().mean().item()
        out["train/termination_rate"] = nxt["terminated"].squeeze(-1)[done].float().mean().item()
    scales = env.cfg.rewards.scales
    for key, value in nxt["reward_terms"].items():
        out[f"reward_terms/{key}"] = value.mean().item()
    track = nxt["reward_terms", "tracking_xy"].mean().item()
    out["train/tracking_xy"] = track / (scales["tracking_xy"] * env.dt)
    out["train/blowups"] = float(env.blowup_count)
    emb = nxt.get("embodiment")
    for key in ("curriculum_level", "trunk_mass_offset", "joint_limit_scale"):
        if key in emb:
            value = emb[key].float()
            out[f"embodiment/{key}_mean"] = value.mean().item()
            out[f"embodiment/{key}_min"] = value.min().item()
    return out


class BlowupError(RuntimeError):
    """Training stopped because the physics kept blowing up."""


class BlowupMonitor:
    """Blow-ups per env step of each iteration: warn at ``warn_rate``, raise
    :class:`BlowupError` after ``fail_after`` iterations in a row at or above it. The streak
    lives in ``counters["blowup_streak"]`` so that it is checkpointed with the run."""

    def __init__(self, cfg: BlowupConfig, counters: dict) -> None:
        self.cfg = cfg
        self.counters = counters
        counters.setdefault("blowup_streak", 0)
        self.last = (0.0, 0)  # (rate, iteration) of the last update

    def update(self, blowups: int, env_steps: int, iteration: int) -> float:
        """Record one iteration's blow-ups (warn at the threshold); returns its rate."""
        rate = blowups / max(env_steps, 1)
        if rate < self.cfg.warn_rate:
            self.counters["blowup_streak"] = 0
            return rate
        streak = self.counters["blowup_streak"] = self.counters["blowup_streak"] + 1
        warnings.warn(
            f"iteration {iteration}: {rate:.3f} physics blow-ups per env step "
            f"(blowup.warn_rate={self.cfg.warn_rate}); {streak} iteration(s) in a row",
            stacklevel=2,
        )
        self.last = (rate, iteration)
        return rate

    def check(self) -> None:
        """Raise :class:`BlowupError` when the rate stayed high for ``fail_after`` iterations."""
        streak = self.counters["blowup_streak"]
        if self.cfg.fail_after and streak >= self.cfg.fail_after:
            rate, iteration = self.last
            raise BlowupError(
                f"stopping: the blow-up rate stayed >= blowup.warn_rate={self.cfg.warn_rate} "
                f"for {streak} iterations (blowup.fail_after={self.cfg.fail_after}), "
                f"last {rate:.3f} per env step at iteration {iteration}; the env settings "
                "(gains, masses, pushes, randomisation ranges) make the simulation unstable"
            )
