"""The env batch of one or more conditions: each env one trial, its values from the band.

Env ``c * trials + i`` is trial ``i`` of the ``c``-th condition. Every randomisation term is
fixed per env (so trials do not drift across auto-resets): the condition's value where it sets
one, else the band's draw for trial ``i``, else the term's nominal value. A fixed command uses
the env's own ``CommandConfig`` (range low == high on every axis, no resampling, no zero
commands), so no extra machinery is needed. A condition's ``change`` becomes an
:class:`~embodyrl.embodiment.schedule.EmbodimentChange` of its own envs; a ``joint_limit_scale``
change given per leg keeps the condition's other legs (``{FR: 0.1}`` on ``{RL: 0.0}``: both).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torchrl.envs import TransformedEnv

from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.embodiment.schedule import EmbodimentChange
from embodyrl.embodiment.terms import STATE_TERMS, TERM_WIDTH, default_terms, fixed_tensor
from embodyrl.envs import Go2EnvConfig
from embodyrl.robots.go2 import SIM_DT
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.conditions import Condition, resolve_conditions
from embodyrl.tasks.factory import make_env


def condition_env_cfg(
    condition: Condition, env_cfg: Mapping[str, Any] | None, band: EvaluationBand | None
) -> dict[str, Any]:
    """``env_cfg`` (overrides of ``Go2EnvConfig``) with the condition's command and the band's
    sensor noise. A fixed command replaces the run's whole command config (none of the
    training's sampling options, e.g. ``axis_only_prob``, may zero or change it)."""
    cfg = dict(to_plain(env_cfg) or {})
    if condition.command is not None:
        c = condition.command
        cfg["commands"] = {
            "vx": (c.vx, c.vx),
            "vy": (c.vy, c.vy),
            "yaw_rate": (c.yaw_rate, c.yaw_rate),
            "resample_prob": 0.0,
            "zero_prob": 0.0,
            "deadband": 0.0,
        }
    if band is not None and band.sensor_noise:
        cfg["sensor_noise"] = {**cfg.get("sensor_noise", {}), "enabled": True}
    return cfg


def _term_rows(
    name: str, condition: Condition, trials: int, draws: Mapping[str, torch.Tensor]
) -> torch.Tensor:
    if name in condition.embodiment:
        value = fixed_tensor(name, condition.embodiment[name])
        if value.shape[0] not in (1, trials):
            raise ValueError(
                f"condition {condition.name!r}: term {name!r} has {value.shape[0]} rows for "
                f"{trials} trials (give one value or one row per trial)"
            )
        return value.expand(trials, TERM_WIDTH[name])
    if name in draws:
        return draws[name]
    return torch.full((trials, TERM_WIDTH[name]), default_terms()[name].nominal)


def control_dt(env_cfg: Mapping[str, Any] | None) -> float:
    """Seconds per control step of an env built from ``env_cfg`` (overrides of Go2EnvConfig)."""
    return SIM_DT * dataclass_from_dict(Go2EnvConfig, env_cfg, "env").n_substeps


def check_same_trial_clock(
    env_cfg: Mapping[str, Any] | None, other: Mapping[str, Any] | None, who: str
) -> None:
    """Refuse ``other`` (a second model's env config) unless its episodes have the same length
    and control step as ``env_cfg``'s: models compared on "the same trials" must run them for
    the same time (a short training episode would end a trial early and count it survived)."""
    mine = dataclass_from_dict(Go2EnvConfig, env_cfg, "env")
    theirs = dataclass_from_dict(Go2EnvConfig, other, "env")
    for key in ("episode_length", "n_substeps"):
        if getattr(mine, key) != getattr(theirs, key):
            raise ValueError(
                f"{who}: its env has {key}={getattr(theirs, key)}, the base policy's "
                f"{getattr(mine, key)}; every model must run the same trials for the same time "
                "(evaluate a checkpoint trained with the base policy's episode settings)"
            )


def change_index(condition: Condition, env_cfg: Mapping[str, Any] | None) -> int | None:
    """The 0-based control step that first runs ``condition``'s change (None: no change);
    it must lie inside the episode, after its first step."""
    if condition.change is None:
        return None
    cfg = dataclass_from_dict(Go2EnvConfig, env_cfg, "env")
    index = condition.change.index(control_dt(env_cfg))
    if not 1 <= index < cfg.episode_length:
        raise ValueError(
            f"condition {condition.name!r}: change.at_s={condition.change.at_s} is control step "
            f"{index}; it must lie in [1, {cfg.episode_length}) (the episode length)"
        )
    return index


def _change_values(condition: Condition) -> dict[str, Any]:
    values = dict(condition.change.values)
    legs, base = values.get("joint_limit_scale"), condition.embodiment.get("joint_limit_scale")
    if isinstance(legs, Mapping) and isinstance(base, Mapping):
        values["joint_limit_scale"] = {**base, **legs}
    return values


def condition_schedule(
    conditions: Sequence[Condition], trials: int, index: int | None
) -> list[EmbodimentChange]:
    """One change per condition that has one, on its own envs, first run at step ``index``."""
    return [
        EmbodimentChange(
            index + 1, torch.arange(c * trials, (c + 1) * trials), **_change_values(cond)
        )
        for c, cond in enumerate(conditions)
        if cond.change is not None
    ]


def condition_randomization(
    conditions: Sequence[Condition],
    trials: int,
    seed: int,
    band: EvaluationBand | None,
    change_at: int | None = None,
) -> dict[str, Any]:
    """Keyword arguments of ``EmbodimentRandomization`` for the stacked conditions; their
    changes (if any) first run at control step ``change_at`` (:func:`change_index`)."""
    draws = band.draw(trials, seed) if band is not None else {}
    terms: dict[str, Any] = {
        name: {
            "enabled": True,
            "fixed": torch.cat([_term_rows(name, c, trials, draws) for c in conditions]),
        }
        for name in STATE_TERMS
    }
    push = any(c.push for c in conditions) or (band is not None and band.pushes)
    terms["push"] = {"enabled": push}
    out: dict[str, Any] = {"terms": terms, "curriculum": None}
    if any(c.change is not None for c in conditions):
        if change_at is None:
            raise ValueError("conditions with a change need change_at (see change_index)")
        out["schedule"] = condition_schedule(conditions, trials, change_at)
    return out


def make_condition_env(
    conditions: Condition | str | Sequence[Condition | str],
    trials: int,
    seed: int,
    env_cfg: Mapping[str, Any] | None = None,
    band: EvaluationBand | None = None,
    *,
    nthread: int | None = None,
) -> TransformedEnv:
    """One env batch of ``len(conditions) * trials`` envs (see the module docstring).

    ``band=None`` starts every trial from the nominal pose with no nuisance draws and no sensor
    noise (a clean, deterministic setting). The conditions must share one command and one push
    setting (:attr:`Condition.batch_key`).
    """
    if isinstance(conditions, Condition | str):
        conditions = [conditions]
    conds = [c if isinstance(c, Condition) else resolve_conditions([c])[0] for c in conditions]
    if not conds:
        raise ValueError("make_condition_env needs at least one condition")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be an integer >= 1, got {trials!r}")
    keys = {c.batch_key for c in conds}
    if len(keys) > 1:
        raise ValueError(
            f"conditions {[c.name for c in conds]} differ in command or pushes "
            f"({sorted(keys, key=str)}); only conditions with one command share an env"
        )
    cfg = condition_env_cfg(conds[0], env_cfg, band)
    index = change_index(conds[0], cfg)
    randomization = condition_randomization(conds, trials, seed, band, index)
    return make_env(len(conds) * trials, seed, cfg, randomization, nthread=nthread)


__all__ = [
    "change_index",
    "check_same_trial_clock",
    "condition_env_cfg",
    "condition_randomization",
    "condition_schedule",
    "control_dt",
    "make_condition_env",
]
