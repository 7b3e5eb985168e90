"""Metrics of a mid-episode change, split at the change: before it and after it.

A trajectory of T control steps whose change first runs at step index ``k`` (the step that
starts ``at_s`` seconds into the episode) splits into ``before`` (steps ``[0, k)``) and
``after`` (steps ``[k, T)``, started from the state at the change). Each part gets the full
:func:`~embodyrl.eval.metrics.trial_metrics`; a trial that failed before the change counts as
failed at the first step after it (zero return, distance and time alive after the change), so
the after-change numbers never forget a trial the change did not meet (its fall, not that
step's blow-up or joint speeds, which belong to the next episode). ``alive_at_change`` says how
many it met.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from tensordict import TensorDict

from embodyrl.eval.metrics import FailureRule, summarize, trial_metrics
from embodyrl.eval.rollout import PROBE, PROBED
from embodyrl.keys import BLOWUP, NEXT, TERMINATED

BEFORE, AFTER = "before_change", "after_change"


def split_trajectory(traj: TensorDict, index: int, fail_step: torch.Tensor) -> tuple:
    """(before, after) trajectories of ``traj`` (see the module docstring); ``fail_step`` [N]
    is the whole episode's first failing step."""
    steps = traj["steps"]
    t = steps.shape[1]
    if not 1 <= index < t:
        raise ValueError(f"change step index {index} must lie in [1, {t}) (the steps rolled out)")
    before = TensorDict({"steps": steps[:, :index], "start": traj["start"]}, batch_size=traj.shape)
    after_steps = steps[:, index:].clone()
    at_change = steps[:, index - 1].get(NEXT).get(PROBE).select(*PROBED)
    failed_before = fail_step < index
    flag = failed_before.reshape(-1, *([1] * (after_steps.get((NEXT, TERMINATED)).dim() - 2)))
    done = after_steps.get((NEXT, TERMINATED))
    done[:, 0] |= flag
    after_steps.set((NEXT, TERMINATED), done)
    # its first step after the change belongs to the next episode (the env was reset): none of
    # that step's blow-up or joint speeds are the failed trial's
    blowup = after_steps.get((NEXT, BLOWUP))
    blowup[:, 0] &= ~flag
    after_steps.set((NEXT, BLOWUP), blowup)
    qdot = after_steps.get((NEXT, PROBE, "joint_vel"))
    qdot[:, 0] = torch.where(failed_before.unsqueeze(-1), math.nan, qdot[:, 0])
    after_steps.set((NEXT, PROBE, "joint_vel"), qdot)
    after = TensorDict({"steps": after_steps, "start": at_change}, batch_size=traj.shape)
    return before, after


def split_metrics(
    traj: TensorDict,
    index: int,
    fail_step: torch.Tensor,
    dt: float,
    reward_cfg: Any,
    rule: FailureRule | None = None,
) -> dict[str, TensorDict]:
    """``{before_change: per-trial metrics [N], after_change: per-trial metrics [N]}``."""
    before, after = split_trajectory(traj, index, fail_step)
    return {
        BEFORE: trial_metrics(before, dt, reward_cfg, rule),
        AFTER: trial_metrics(after, dt, reward_cfg, rule),
    }


def summarize_split(per_trial: TensorDict, index: int, dt: float) -> dict[str, Any]:
    """``{change_s, alive_at_change, before_change: summary, after_change: summary}`` of rows
    that hold both parts."""
    alive = (per_trial["fail_step"] >= index).float().mean().item()
    return {
        "change_s": index * dt,
        "alive_at_change": alive,
        BEFORE: summarize(per_trial[BEFORE], dt),
        AFTER: summarize(per_trial[AFTER], dt),
    }


__all__ = ["AFTER", "BEFORE", "split_metrics", "split_trajectory", "summarize_split"]
