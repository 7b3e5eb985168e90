"""Evaluate a policy on named conditions, with description probes, and check criteria.

Conditions that share a command run in one env batch (each env its own trial); every
description probe of a group runs on a freshly built env with the same seed, so Oracle and No
Adaptation meet the same trials: the same starts, nuisance draws and sensor-noise stream.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from tensordict.nn import TensorDictModuleBase

from embodyrl.eval.change import summarize_split
from embodyrl.eval.descriptions import TRUE, description_name, probe_policy
from embodyrl.eval.estimates import ADAPTIVE, AdaptiveProbe, estimate_metrics, summarize_estimates
from embodyrl.eval.locomotion import evaluate_trials
from embodyrl.eval.metrics import FailureRule, summarize
from embodyrl.eval.rollout import base_go2
from embodyrl.eval.threads import EVAL_TORCH_THREADS
from embodyrl.eval.threads import torch_threads as threads_for_eval
from embodyrl.eval.video import playback_fps, record_episode
from embodyrl.logging import write_gif
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.condition_env import change_index, make_condition_env
from embodyrl.tasks.conditions import Condition, resolve_conditions

ResultCallback = Callable[[str, str, dict[str, Any]], None]
DEFAULT_BAND = EvaluationBand()


def as_conditions(entries: Sequence[Condition | str | Mapping[str, Any]]) -> list[Condition]:
    """Conditions, names, set names and inline mappings -> conditions, in order, each once
    (two sets that both list a condition evaluate it once)."""
    plain = [e.as_config() if isinstance(e, Condition) else e for e in entries]
    return resolve_conditions(plain)


def group_by_command(conditions: Sequence[Condition]) -> list[list[Condition]]:
    """Conditions in batches that can share one env (same command and pushes), in order."""
    groups: dict[tuple, list[Condition]] = {}
    for cond in conditions:
        groups.setdefault(cond.batch_key, []).append(cond)
    return list(groups.values())


def evaluate_conditions(
    policy: TensorDictModuleBase,
    conditions: Sequence[Condition | str | Mapping[str, Any]],
    *,
    trials: int = 100,
    seed: int = 123,
    env_cfg: Mapping[str, Any] | None = None,
    num_steps: int | None = None,
    descriptions: Sequence[Any] = (TRUE,),
    band: EvaluationBand | None = DEFAULT_BAND,
    rule: FailureRule | None = None,
    on_result: ResultCallback | None = None,
    adaptive: AdaptiveProbe | None = None,
    torch_threads: int | None = EVAL_TORCH_THREADS,
    done: Mapping[str, Mapping[str, dict[str, Any]]] | None = None,
) -> dict[str, dict[str, dict[str, Any]]]:
    """``{condition: {description: summary}}`` for every condition and description probe.

    ``conditions`` are :class:`Condition` objects, names, set names or inline mappings;
    ``band=None`` starts every trial clean (nominal pose, no nuisance draws, no sensor
    noise). ``on_result(condition, description, summary)`` is called as each result is
    ready (to save partial runs). The description ``adaptive`` runs ``adaptive`` (an
    :class:`~embodyrl.eval.estimates.AdaptiveProbe`) instead of ``policy``, on the same trials,
    and adds its estimate errors to the summary (:func:`~embodyrl.eval.estimates.
    summarize_estimates`). Every description rebuilds its env from ``seed``, so
    ``descriptions=["adaptive"]`` alone gives exactly the adaptive rows of a run that also
    has the Oracle and No Adaptation rows; an empty list is refused. torch runs on
    ``torch_threads`` threads meanwhile (:mod:`embodyrl.eval.threads`; None: unchanged).
    ``done``: results measured before under the same protocol (an interrupted run's); a
    description whose results ``done`` holds for every condition of a command group is not
    run again (the other groups' trials do not depend on it: each run rebuilds from ``seed``).
    """
    conds = as_conditions(conditions)
    names = [description_name(d) for d in descriptions]
    if not names:
        raise ValueError(
            "descriptions=[]: nothing to evaluate; give true, nominal or a condition name, or "
            f"an adaptive policy (the recipe's adapter=<checkpoint>) for the {ADAPTIVE!r} row only"
        )
    if ADAPTIVE in names and adaptive is None:
        raise ValueError(
            f"description {ADAPTIVE!r} needs an adaptive policy (the recipe's adapter=<checkpoint>)"
        )
    with threads_for_eval(torch_threads):
        return _evaluate(
            policy, conds, names, trials, seed, env_cfg, num_steps, band, rule, on_result,
            adaptive, done or {},
        )  # fmt: skip


def _evaluate(
    policy, conds, names, trials, seed, env_cfg, num_steps, band, rule, on_result, adaptive, done
):
    results: dict[str, dict[str, dict[str, Any]]] = {c.name: {} for c in conds}
    for group in group_by_command(conds):
        for name in names:
            if all(name in done.get(c.name, {}) for c in group):  # measured before
                for cond in group:
                    results[cond.name][name] = done[cond.name][name]
                continue
            env = make_condition_env(group, trials, seed, env_cfg, band)
            if name == ADAPTIVE:
                env.append_transform(adaptive.window())
                fed, keep = adaptive.fed(), adaptive.keys
            else:
                fed, keep = probe_policy(policy, name, env_cfg), ()
            split = change_index(group[0], env_cfg)
            per_trial = evaluate_trials(env, fed, num_steps, rule, keep=keep, split_at=split)
            if keep:
                kept, fail_step = per_trial.pop("kept"), per_trial["fail_step"]
                per_trial = per_trial.update(estimate_metrics(kept, fail_step, adaptive.columns))
            dt = base_go2(env).dt
            env.close()
            for i, cond in enumerate(group):
                rows = per_trial[i * trials : (i + 1) * trials]
                summary = summarize(rows, dt)
                if split is not None:
                    summary.update(summarize_split(rows, split, dt))
                if keep:
                    summary.update(summarize_estimates(rows))
                results[cond.name][name] = summary
                if on_result is not None:
                    on_result(cond.name, name, summary)
    return results


#: A card's GIF: every 4th control step at 240 x 180 keeps 5 s under the 1 MB budget.
CARD_EVERY = 4
CARD_FRAME = {"width": 240, "height": 180}


def record_condition_videos(
    policy: TensorDictModuleBase,
    conditions: Sequence[Condition | str | Mapping[str, Any]],
    out_dir: str | Path,
    *,
    num_steps: int = 250,
    seed: int = 123,
    env_cfg: Mapping[str, Any] | None = None,
    band: EvaluationBand | None = DEFAULT_BAND,
    description: Any = TRUE,
) -> list[Path]:
    """A GIF per condition (``out_dir/<name>.gif``, real time) of trial 0 of the deterministic
    policy; needs headless OpenGL (see :mod:`embodyrl.eval.video`). Sized for a model card:
    240 x 180, every 4th control step (12.5 fps), about 0.65 MB for 5 s."""
    conds = as_conditions(conditions)
    out = Path(out_dir)
    if conds:
        out.mkdir(parents=True, exist_ok=True)
    fed = probe_policy(policy, description, env_cfg)
    paths = []
    for cond in conds:
        env = make_condition_env(cond, 1, seed, env_cfg, band)
        frames = record_episode(env, fed, num_steps, every=CARD_EVERY, **CARD_FRAME)
        fps = playback_fps(env, every=CARD_EVERY)
        paths.append(write_gif(frames, out / f"{cond.name}.gif", fps=fps))
        env.close()
    return paths


_OPS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt}


def parse_rule(where: str, rule: Any) -> tuple[str, float]:
    """``">= 0.8"`` or ``[">=", 0.8]`` -> (op, threshold)."""
    parts = rule.split() if isinstance(rule, str) else list(rule)
    if len(parts) != 2 or parts[0] not in _OPS:
        raise ValueError(
            f"criterion {where}={rule!r}: write '<op> <number>' with op in {list(_OPS)}"
        )
    try:
        return parts[0], float(parts[1])
    except ValueError:
        raise ValueError(f"criterion {where}={rule!r}: threshold is not a number") from None


def check_criteria(
    results: Mapping[str, Mapping[str, Mapping[str, Any]]],
    criteria: Mapping[str, Mapping[str, Any]] | None,
    description: str = TRUE,
) -> dict[str, dict[str, Any]]:
    """``"condition/metric" -> {value, op, threshold, passed}`` for every criterion whose
    condition was evaluated with ``description``. A metric that is not in the results, or is
    undefined (None), raises / fails rather than passing silently."""
    verdicts = {}
    for cond, rules in (criteria or {}).items():
        summary = results.get(cond, {}).get(description)
        if summary is None:
            continue
        for metric, rule in rules.items():
            op, threshold = parse_rule(f"{cond}.{metric}", rule)
            if metric not in summary:
                raise ValueError(
                    f"criterion {cond}.{metric}: no such metric; metrics: {sorted(summary)}"
                )
            value = summary[metric]
            passed = value is not None and bool(_OPS[op](value, threshold))
            verdicts[f"{cond}/{metric}"] = {
                "value": value,
                "op": op,
                "threshold": threshold,
                "passed": passed,
            }
    return verdicts


__all__ = [
    "DEFAULT_BAND",
    "as_conditions",
    "check_criteria",
    "evaluate_conditions",
    "group_by_command",
    "make_condition_env",
    "record_condition_videos",
]
