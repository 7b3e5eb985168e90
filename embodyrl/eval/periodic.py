"""``PeriodicEvaluator``: the trainer's evaluator (contract 6), built from a recipe's ``eval:``.

``evaluator(policy, iteration) -> (metrics, videos)``: every ``every`` iterations it runs the
deterministic policy for one episode on ``num_envs`` trials of the nominal robot under random
commands (``eval/<metric>``) and of each of ``conditions`` (``eval/<condition>/<metric>``),
under the evaluation band; with ``video`` it also renders one trial of ``video_condition``.
Each evaluation rebuilds its envs from the same seed, so every iteration meets the same
trials and the curves compare like with like.

``descriptions: [true, nominal]`` also runs every condition with the canonical Go2's
description (the paper's *No Adaptation*), on the same trials, logged as
``eval/no_adaptation/<metric>`` and ``eval/<condition>/no_adaptation/<metric>``: the curves
then show the Oracle - No Adaptation gap, i.e. how much the policy uses its description.
The default ``[true]`` evaluates the Oracle only.

``criteria: <condition set>`` also evaluates that set's conditions and checks its criteria
(:func:`embodyrl.tasks.criteria.set_criteria`, e.g. the walking criteria of
``nominal_commands``) on the Oracle: ``eval/criteria_met`` is 1.0 when all pass, and
``eval/criteria_passed`` counts those that do (the trainer's ``stop_at_criteria`` reads them).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
from tensordict.nn import TensorDictModuleBase

from embodyrl.config_utils import to_plain
from embodyrl.eval.conditions import DEFAULT_BAND, check_criteria, evaluate_conditions, parse_rule
from embodyrl.eval.descriptions import NOMINAL, TRUE
from embodyrl.eval.video import playback_fps, record_episode
from embodyrl.tasks.condition_env import make_condition_env
from embodyrl.tasks.conditions import Condition, resolve_conditions
from embodyrl.tasks.criteria import set_criteria

#: The ``eval:`` keys and their defaults.
DEFAULTS: dict[str, Any] = {
    "every": 25,
    "num_envs": 64,
    "steps": None,
    "conditions": [],
    "video": False,
    "video_condition": None,
    "video_steps": 250,
    "descriptions": [True],
    "criteria": None,
}
BASELINE = "nominal"  # the condition logged without a prefix: intact robot, random commands
CRITERIA_MET = "eval/criteria_met"  # 1.0 when every criterion of eval.criteria passes

#: Description probe -> the metric-name segment after the condition ("" for the Oracle).
PROBE_SEGMENTS = {TRUE: "", NOMINAL: "no_adaptation/"}

Videos = dict[str, tuple[np.ndarray, int]]


def _descriptions(value: Any) -> list[str]:
    """``eval.descriptions`` checked: a non-empty list of distinct entries of true / nominal."""
    allowed = "a non-empty list of distinct entries of [true, nominal]"
    if not isinstance(value, list | tuple) or not value:
        raise ValueError(f"eval.descriptions={value!r} is not allowed: use {allowed}")
    names = [TRUE if v is True else v for v in value]
    if any(n not in PROBE_SEGMENTS for n in names) or len(set(names)) != len(names):
        raise ValueError(f"eval.descriptions={value!r} is not allowed: use {allowed}")
    return names


def _integer(key: str, value: Any, low: int, allow_none: bool = False) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        allowed = f"an integer >= {low}" + (" or null" if allow_none else "")
        raise ValueError(f"eval.{key}={value!r} is not allowed: use {allowed}")
    return value


class PeriodicEvaluator:
    """See the module docstring. ``eval_cfg`` holds the keys of :data:`DEFAULTS`;
    ``env_cfg`` the recipe's env overrides; ``seed`` the evaluation seed."""

    def __init__(
        self, eval_cfg: Mapping[str, Any] | None, env_cfg: Mapping[str, Any] | None, seed: int
    ) -> None:
        cfg = dict(to_plain(eval_cfg) or {})
        unknown = sorted(set(cfg) - set(DEFAULTS))
        if unknown:
            raise ValueError(
                f"unknown eval keys {unknown} ({', '.join(f'{k}={cfg[k]!r}' for k in unknown)}); "
                f"allowed: {sorted(DEFAULTS)}"
            )
        cfg = {**DEFAULTS, **cfg}
        self.every = _integer("every", cfg["every"], 0)
        self.num_envs = _integer("num_envs", cfg["num_envs"], 1)
        self.steps = _integer("steps", cfg["steps"], 1, allow_none=True)
        self.video_steps = _integer("video_steps", cfg["video_steps"], 1)
        if not isinstance(cfg["video"], bool):
            raise ValueError(f"eval.video={cfg['video']!r} is not allowed: use true or false")
        self.video = cfg["video"]
        self.descriptions = _descriptions(cfg["descriptions"])
        self.criteria = self._criteria(cfg["criteria"])
        extra = [cfg["criteria"]] if self.criteria else []
        self.conditions = self._resolve(
            "conditions", [BASELINE, *(cfg["conditions"] or []), *extra]
        )
        video_condition = cfg["video_condition"] or BASELINE
        self.video_condition = self._resolve("video_condition", [video_condition])[0]
        self.env_cfg = to_plain(env_cfg)
        self.seed = int(seed)

    @staticmethod
    def _resolve(key: str, entries: list[Any]) -> list[Condition]:
        try:
            return resolve_conditions(entries)
        except ValueError as e:
            raise ValueError(f"eval.{key}={entries!r} is not allowed: {e}") from None

    @staticmethod
    def _criteria(name: Any) -> dict[str, dict[str, Any]]:
        if name is None:
            return {}
        try:
            criteria = set_criteria(name)
            for cond, rules in criteria.items():
                for metric, rule in rules.items():
                    parse_rule(f"{cond}.{metric}", rule)
        except ValueError as e:
            raise ValueError(f"eval.criteria={name!r} is not allowed: {e}") from None
        return criteria

    def due(self, iteration: int) -> bool:
        """Whether ``iteration`` is an evaluation iteration."""
        return self.every > 0 and iteration % self.every == 0

    def __call__(
        self, policy: TensorDictModuleBase, iteration: int
    ) -> tuple[dict[str, float], Videos]:
        if not self.due(iteration):
            return {}, {}
        results = evaluate_conditions(
            policy,
            self.conditions,
            trials=self.num_envs,
            seed=self.seed,
            env_cfg=self.env_cfg,
            num_steps=self.steps,
            descriptions=self.descriptions,
        )
        metrics = {}
        for name, by_description in results.items():
            condition = "eval/" if name == BASELINE else f"eval/{name}/"
            for description, summary in by_description.items():
                prefix = condition + PROBE_SEGMENTS[description]
                for key, value in summary.items():
                    if value is not None:
                        metrics[prefix + key] = float(value)
        if self.criteria:
            verdicts = check_criteria(results, self.criteria)
            passed = sum(v["passed"] for v in verdicts.values())
            metrics["eval/criteria_passed"] = float(passed)
            metrics[CRITERIA_MET] = float(passed == len(verdicts))
        return metrics, self._videos(policy, iteration)

    def _videos(self, policy: TensorDictModuleBase, iteration: int) -> Videos:
        if not self.video:
            return {}
        env = make_condition_env(self.video_condition, 1, self.seed, self.env_cfg, DEFAULT_BAND)
        try:
            frames = record_episode(env, policy, self.video_steps, every=2)
        except RuntimeError as e:
            warnings.warn(f"no evaluation video at iteration {iteration}: {e}", stacklevel=2)
            return {}
        finally:
            env.close()
        return {"eval_video": (frames, playback_fps(env, every=2))}


__all__ = ["CRITERIA_MET", "DEFAULTS", "PROBE_SEGMENTS", "PeriodicEvaluator"]
