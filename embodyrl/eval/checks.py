"""An evaluation's settings checked before its first env step: every condition's env config
(a command of 50 m/s fails here, not after training or evaluating), the conditions to
record, the criteria and the folder results go to. Each error names the key, the value and
what is allowed.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.envs import Go2EnvConfig
from embodyrl.eval.conditions import as_conditions, parse_rule
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.condition_env import condition_env_cfg
from embodyrl.tasks.conditions import Condition

__all__ = ["check_condition_envs", "check_criteria_spec", "check_output_dir", "named_conditions"]


def named_conditions(key: str, entries: Any) -> list[Condition]:
    """``entries`` (names, sets, inline mappings) as conditions; an error names ``key``."""
    entries = to_plain(entries) or []
    try:
        return as_conditions(entries)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{key}={entries!r} is not allowed: {e}") from None


def check_condition_envs(
    key: str,
    conditions: Sequence[Condition],
    env_cfg: Mapping[str, Any] | None,
    band: EvaluationBand | None = None,
) -> None:
    """Each condition's env config (the run's ``env_cfg`` with its command) is a valid
    ``Go2EnvConfig``; the error names ``key``, the condition and the bad value."""
    for cond in conditions:
        try:
            dataclass_from_dict(Go2EnvConfig, condition_env_cfg(cond, env_cfg, band), "env")
        except (TypeError, ValueError) as e:
            raise ValueError(f"{key}: condition {cond.name!r} is not allowed: {e}") from None


def check_criteria_spec(criteria: Any, key: str = "criteria") -> None:
    """``{condition: {metric: "<op> <number>"}}`` with every rule well formed."""
    criteria = to_plain(criteria)
    if criteria is None:
        return
    allowed = 'a mapping {condition: {metric: "<op> <number>"}}'
    if not isinstance(criteria, Mapping):
        raise ValueError(f"{key}={criteria!r} is not allowed: use {allowed}")
    for cond, rules in criteria.items():
        if not isinstance(rules, Mapping):
            raise ValueError(f"{key}.{cond}={rules!r} is not allowed: use {allowed}")
        for metric, rule in rules.items():
            try:
                parse_rule(f"{key}.{cond}.{metric}", rule)
            except (TypeError, ValueError) as e:
                raise ValueError(f"{e} ({key}: use {allowed})") from None


def check_output_dir(key: str, path: str | Path | None) -> None:
    """``path`` can be created and written to (before the work whose results go there)."""
    if path is None:
        return
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as e:
        raise ValueError(
            f"{key}={str(path)!r} is not allowed: it cannot be written to ({e.strerror or e}); "
            "use a writable folder"
        ) from None
