"""The evaluation conditions of the URMA training issue and the paper's hardware protocol.

A condition fixes the embodiment (via :func:`~embodyrl.embodiment.fixed_embodiment`) and the
command: ``"random"`` samples the training command ranges, a number is a fixed forward speed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tensordict.nn import TensorDictModuleBase

from embodyrl.config_utils import to_plain
from embodyrl.embodiment import fixed_embodiment
from embodyrl.eval.locomotion import evaluate_policy
from embodyrl.tasks.factory import make_env


@dataclass
class Condition:
    """One evaluation setting: a fixed embodiment and a command."""

    embodiment: dict[str, Any] = field(default_factory=dict)
    command: float | str = "random"


CONDITIONS: dict[str, Condition] = {
    "nominal": Condition(),
    "nominal_forward": Condition(command=0.5),
    "fr_leg_0.3": Condition({"joint_limit_scale": {"FR": 0.3}}, command=0.5),
    "fr_leg_0.1": Condition({"joint_limit_scale": {"FR": 0.1}}, command=0.5),
    "payload_2.5kg": Condition({"trunk_mass_offset": 2.5}, command=0.5),
    "payload_5kg": Condition({"trunk_mass_offset": 5.0}, command=0.5),
}


def _env_cfg(base: Mapping[str, Any] | None, command: float | str) -> dict[str, Any]:
    cfg = dict(to_plain(base) or {})
    if command != "random":
        v = float(command)
        cfg["commands"] = {
            **cfg.get("commands", {}),
            "vx": (v, v),
            "vy": (0.0, 0.0),
            "yaw_rate": (0.0, 0.0),
            "resample_prob": 0.0,
            "zero_prob": 0.0,
        }
    return cfg


def evaluate_conditions(
    policy: TensorDictModuleBase,
    names: Sequence[str] = tuple(CONDITIONS),
    *,
    num_envs: int = 64,
    seed: int = 123,
    env_cfg: Mapping[str, Any] | None = None,
    num_steps: int | None = None,
) -> dict[str, dict[str, float]]:
    """Metrics of :func:`evaluate_policy` for each named condition (one env batch each)."""
    unknown = sorted(set(names) - set(CONDITIONS))
    if unknown:
        raise ValueError(f"unknown conditions {unknown}; known: {sorted(CONDITIONS)}")
    results = {}
    for name in names:
        env = make_condition_env(name, num_envs, seed, env_cfg)
        results[name] = evaluate_policy(env, policy, num_steps)
        env.close()
    return results


def record_condition_videos(
    policy: TensorDictModuleBase,
    names: Sequence[str],
    out_dir: str | Path,
    *,
    num_steps: int = 250,
    seed: int = 123,
    env_cfg: Mapping[str, Any] | None = None,
) -> list[Path]:
    """A GIF per named condition (``out_dir/<name>.gif``, real time, one env) of the
    deterministic policy; needs headless OpenGL (see :mod:`embodyrl.eval.video`)."""
    from embodyrl.eval.video import playback_fps, record_episode
    from embodyrl.logging import write_gif

    out = Path(out_dir)
    if names:
        out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in names:
        env = make_condition_env(name, 1, seed, env_cfg)
        frames = record_episode(env, policy, num_steps, every=2)
        paths.append(write_gif(frames, out / f"{name}.gif", fps=playback_fps(env, every=2)))
        env.close()
    return paths


def make_condition_env(
    name: str, num_envs: int, seed: int, env_cfg: Mapping[str, Any] | None = None
):
    """The env batch of condition ``name``: its fixed embodiment and its command."""
    if name not in CONDITIONS:
        raise ValueError(f"unknown condition {name!r}; known: {sorted(CONDITIONS)}")
    cond = CONDITIONS[name]
    randomization = {"terms": fixed_embodiment(**cond.embodiment)}
    return make_env(num_envs, seed, _env_cfg(env_cfg, cond.command), randomization)


#: The issue's acceptance criteria: condition -> {metric: (comparison, threshold)}.
CRITERIA: dict[str, dict[str, tuple[str, float]]] = {
    "nominal": {"tracking_xy": (">=", 0.7), "survival": (">=", 0.95)},
    "fr_leg_0.3": {"survival": (">=", 0.8), "forward_speed": (">=", 0.25)},
    "payload_5kg": {"survival": (">=", 0.8), "forward_speed": (">=", 0.25)},
}


def check_criteria(
    results: Mapping[str, Mapping[str, float]], names: Sequence[str] | None = None
) -> dict[str, bool]:
    """``"condition/metric" -> passed`` for every criterion whose condition was evaluated."""
    verdicts = {}
    for cond, rules in CRITERIA.items():
        if cond not in results or (names is not None and cond not in names):
            continue
        for metric, (op, threshold) in rules.items():
            value = results[cond][metric]
            verdicts[f"{cond}/{metric}"] = value >= threshold if op == ">=" else value <= threshold
    return verdicts
