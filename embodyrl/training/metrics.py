"""What a PPO iteration logs about its batch, and the blow-up escalation."""

from __future__ import annotations

import warnings

from tensordict import TensorDictBase

from embodyrl import keys
from embodyrl.training.config import BlowupConfig

__all__ = ["BlowupMonitor", "BlowupError", "batch_metrics"]


def batch_metrics(data: TensorDictBase, env) -> dict[str, float]:
    """Training statistics of one collected batch [N, T] (``env``: the batch's ``Go2Env``)."""
    nxt = data[keys.NEXT]
    done = nxt[keys.DONE].squeeze(-1)
    out: dict[str, float] = {"train/reward": nxt[keys.REWARD].mean().item()}
    if bool(done.any()):
        out["train/episode_return"] = nxt[keys.EPISODE_REWARD][done].mean().item()
        out["train/episode_length"] = nxt[keys.STEP_COUNT][done].float().mean().item()
        terminated = nxt[keys.TERMINATED].squeeze(-1)[done]
        out["train/termination_rate"] = terminated.float().mean().item()
    for name, value in nxt[keys.REWARD_TERMS].items():
        out[f"reward_terms/{name}"] = value.mean().item()
    tracking = {"tracking_xy": nxt[keys.reward_term("tracking_xy")]}
    out["train/tracking_xy"] = env.unweighted_reward_terms(tracking)["tracking_xy"].mean().item()
    out["train/blowups"] = float(env.blowup_count)
    emb = nxt[keys.EMBODIMENT]
    for name in ("curriculum_level", "trunk_mass_offset", "joint_limit_scale"):
        if name in emb:
            value = emb[name].float()
            out[f"embodiment/{name}_mean"] = value.mean().item()
            out[f"embodiment/{name}_min"] = value.min().item()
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
