"""Closed-loop locomotion metrics of a policy over the first episode of every env."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from tensordict import NestedKey, TensorDict
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType

from embodyrl.eval.change import split_metrics
from embodyrl.eval.metrics import FailureRule, summarize, trial_metrics
from embodyrl.eval.rollout import base_go2, run_trials


def episode_steps(env: EnvBase, num_steps: int | None) -> int:
    """``num_steps`` checked against the env's episode length (the default)."""
    length = base_go2(env).cfg.episode_length
    steps = length if num_steps is None else int(num_steps)
    if not 1 <= steps <= length:
        raise ValueError(
            f"num_steps={num_steps} must lie in [1, {length}] (the episode length): "
            "metrics cover the first episode of each trial"
        )
    return steps


def evaluate_trials(
    env: EnvBase,
    policy: TensorDictModuleBase,
    num_steps: int | None = None,
    rule: FailureRule | None = None,
    exploration: ExplorationType = ExplorationType.DETERMINISTIC,
    keep: Sequence[NestedKey] = (),
    split_at: int | None = None,
) -> TensorDict:
    """Per-trial metrics [N] (:func:`~embodyrl.eval.metrics.trial_metrics`), one trial per env;
    with ``keep``, also ``"kept"`` [N, T]: those keys of every step, for metrics of their own;
    with ``split_at`` (a change's first step), also the metrics before and after it
    (:func:`~embodyrl.eval.change.split_metrics`)."""
    go2 = base_go2(env)
    steps = episode_steps(env, num_steps)
    traj = run_trials(env, policy, steps, exploration=exploration, keep=keep)
    per_trial = trial_metrics(traj, go2.dt, go2.cfg.rewards, rule)
    if split_at is not None:
        fail_step = per_trial["fail_step"]
        per_trial.update(split_metrics(traj, split_at, fail_step, go2.dt, go2.cfg.rewards, rule))
    if keep:
        per_trial["kept"] = traj["steps"].select(*keep)
    return per_trial


def evaluate_policy(env: EnvBase, policy: TensorDictModuleBase, **options: Any) -> dict[str, Any]:
    """Summary over all envs of ``env`` (each one trial) of ``policy``'s first episode: see
    :func:`~embodyrl.eval.metrics.summarize` and docs/evaluation.md for every number.
    ``options``: those of :func:`evaluate_trials` (num_steps, rule, exploration)."""
    per_trial = evaluate_trials(env, policy, **options)
    return summarize(per_trial, base_go2(env).dt)


__all__ = ["episode_steps", "evaluate_policy", "evaluate_trials"]
