"""Sensitivity of the deterministic action to each description input (docs/evaluation.md).

:func:`collect_states` rolls the deterministic policy on nominal-body envs (the policy's env
config: its random commands and sensor noise) and keeps every ``every``-th step's input.
:func:`description_sensitivity` then changes one input at a time, in the description only (a
leg's joint range, the trunk mass, Kp, the torque limit) or in the state (sensor-level noise,
another state of the batch) and measures, per leg, the mean over states of the norm over the
leg's 3 joints of the change in the deterministic action (``loc``, action units).

A perturbed description is derived exactly as the env derives its own: the perturbation is
written as randomisation-term values (:func:`~embodyrl.embodiment.terms.fixed_tensor`), mapped
to embodiment fields (:func:`~embodyrl.embodiment.terms.fields_from_terms`, the env's
``joint_limit_scale`` semantics), set on a ``Go2Env`` (validated) and read back with
``Go2Env.description()``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl import keys
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.embodiment.terms import JOINTS_PER_LEG, LEG_NAMES, fields_from_terms, fixed_tensor
from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.eval.rollout import run_trials
from embodyrl.io import file_md5
from embodyrl.modules.loading import load_policy
from embodyrl.provenance import git_commit
from embodyrl.tasks.factory import make_env

#: What a state sample holds: the policy's inputs.
STATE_KEYS = (
    keys.JOINT_DESCRIPTION,
    keys.BODY_DESCRIPTION,
    keys.JOINT_STATE,
    keys.BODY_STATE,
)

#: Description perturbations: row name -> (perturbed leg or None, randomisation-term values).
RANGE_SCALES = (0.3, 0.0)
DESCRIPTION_PERTURBATIONS: dict[str, tuple[str | None, dict[str, Any]]] = {
    **{
        f"{leg} range x{f:.1f}": (leg, {"joint_limit_scale": {leg: f}})
        for leg in LEG_NAMES
        for f in RANGE_SCALES
    },
    "trunk mass +5 kg": (None, {"trunk_mass_offset": 5.0}),
    "trunk mass +7 kg": (None, {"trunk_mass_offset": 7.0}),
    "Kp -25 %": (None, {"kp_scale": 0.75}),
    "torque limit -25 %": (None, {"motor_strength": 0.75}),
}
SENSOR_NOISE_ROW = "state: sensor-level noise"
PERMUTATION_ROW = "state: a different state of the batch"


def _check_count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return value


class _Ticking(TensorDictModuleBase):
    """``policy`` that calls ``tick()`` before each of its first ``limit`` actions (a progress
    bar's update; the collector may run a few steps past the ones kept)."""

    def __init__(self, policy: TensorDictModuleBase, tick: Callable[[], None], limit: int):
        super().__init__()
        self.policy, self.tick, self.left = policy, tick, limit
        self.in_keys, self.out_keys = list(policy.in_keys), list(policy.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.left > 0:
            self.left -= 1
            self.tick()
        return self.policy(tensordict)


def collect_states(
    policy: TensorDictModuleBase,
    env_cfg: Mapping[str, Any] | None,
    num_envs: int,
    steps: int,
    every: int,
    seed: int,
    *,
    nthread: int | None = 1,
    tick: Callable[[], None] | None = None,
) -> TensorDict:
    """Policy inputs [num_envs * (steps // every)] from ``num_envs`` nominal-body envs
    (``env_cfg``: overrides of ``Go2EnvConfig``, e.g. the policy's own) under the
    deterministic policy, taken at steps ``every - 1, 2 * every - 1, ...``. ``tick`` is
    called once per control step (a progress bar)."""
    _check_count("num_envs", num_envs)
    _check_count("steps", steps)
    _check_count("every", every)
    if every > steps:
        raise ValueError(f"every={every} exceeds steps={steps}: no state would be kept")
    env = make_env(num_envs, seed, env_cfg, None, nthread=nthread)
    try:
        actor = policy if tick is None else _Ticking(policy, tick, steps)
        out = run_trials(env, actor, steps, keep=STATE_KEYS)
    finally:
        env.close()
    kept = out["steps"][:, every - 1 :: every].select(*STATE_KEYS)
    return kept.reshape(-1).clone()


def perturbed_descriptions(
    perturbations: Mapping[str, Mapping[str, Any]],
) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """Row name -> (joint description [J, 13], body description [1]) of the nominal Go2 with
    the row's term values (``{term: value}``, as in a condition), as ``Go2Env`` describes it;
    the empty name ``""`` is the nominal Go2 itself."""
    names = ["", *perturbations]
    env = Go2Env(num_envs=len(names), seed=0, nthread=1)
    try:
        for i, name in enumerate(names[1:], start=1):
            terms = {t: fixed_tensor(t, v) for t, v in perturbations[name].items()}
            fields = fields_from_terms(terms)
            env.set_embodiment([i], **{k: v[0] for k, v in fields.items()})
        joint, body = env.description()
        return {name: (joint[i].clone(), body[i].clone()) for i, name in enumerate(names)}
    finally:
        env.close()


@torch.no_grad()
def _loc(policy: TensorDictModuleBase, td: TensorDictBase) -> torch.Tensor:
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        return policy(td.clone()).get(keys.LOC)


def _per_leg(delta: torch.Tensor) -> dict[str, float]:
    norm = delta.reshape(*delta.shape[:-1], len(LEG_NAMES), JOINTS_PER_LEG).norm(dim=-1)
    return {leg: float(v) for leg, v in zip(LEG_NAMES, norm.mean(dim=0), strict=True)}


def description_sensitivity(
    policy: TensorDictModuleBase,
    states: TensorDictBase,
    *,
    env_cfg: Mapping[str, Any] | None = None,
    perturbations: Mapping[str, tuple[str | None, Mapping[str, Any]]] | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Per-leg change of the deterministic action when one input changes (module docstring).

    ``states`` [S] holds the policy inputs (:data:`STATE_KEYS`); their description is replaced
    by the nominal Go2's for the base action and by each perturbed one for its row.
    ``perturbations`` maps row names to (the perturbed leg or None, ``{term: value}``);
    default :data:`DESCRIPTION_PERTURBATIONS`. ``env_cfg`` (overrides of ``Go2EnvConfig``, the
    policy's) gives the observation scales and the sensor-noise stds of the state rows.

    Returns ``{"rows": {row: {leg: value}}, "perturbations": {row: {"kind", "leg",
    "terms"}}, "summary": ...}`` (see :func:`summarize`), JSON-able.
    """
    if states.batch_dims != 1 or states.numel() < 1:
        raise ValueError(f"states must be a non-empty TensorDict [S], got {states.batch_size}")
    missing = [k for k in STATE_KEYS if k not in states.keys(include_nested=True)]
    if missing:
        raise ValueError(f"states lack the policy inputs {missing}")
    perturbations = DESCRIPTION_PERTURBATIONS if perturbations is None else perturbations
    cfg = dataclass_from_dict(Go2EnvConfig, env_cfg, "env")
    n = states.numel()
    descriptions = perturbed_descriptions({k: terms for k, (_, terms) in perturbations.items()})

    def with_description(name: str) -> TensorDictBase:
        joint, body = descriptions[name]
        td = states.select(*STATE_KEYS).clone()
        td.set(keys.JOINT_DESCRIPTION, joint.expand(n, *joint.shape).clone())
        td.set(keys.BODY_DESCRIPTION, body.expand(n, *body.shape).clone())
        return td

    base_td = with_description("")
    base = _loc(policy, base_td)
    rows: dict[str, dict[str, float]] = {}
    meta: dict[str, dict[str, Any]] = {}
    for name, (leg, terms) in perturbations.items():
        rows[name] = _per_leg(_loc(policy, with_description(name)) - base)
        meta[name] = {"kind": "description", "leg": leg, "terms": dict(terms)}

    g = torch.Generator().manual_seed(seed)
    noisy = base_td.clone()
    js = noisy.get(keys.JOINT_STATE).clone()
    noise = cfg.sensor_noise
    stds = (noise.joint_pos * cfg.obs_scales.joint_pos, noise.joint_vel * cfg.obs_scales.joint_vel)
    for col, std in enumerate(stds):
        js[..., col] += std * torch.randn(js[..., col].shape, generator=g)
    noisy.set(keys.JOINT_STATE, js)
    rows[SENSOR_NOISE_ROW] = _per_leg(_loc(policy, noisy) - base)
    meta[SENSOR_NOISE_ROW] = {
        "kind": "state",
        "leg": None,
        "joint_pos_std_rad": noise.joint_pos,
        "joint_vel_std_rad_s": noise.joint_vel,
    }

    perm = torch.randperm(n, generator=g)
    other = torch.empty_like(perm)
    other[perm] = perm.roll(1)  # a derangement for S > 1: no state is paired with itself
    shuffled = base_td.clone()
    for key in (keys.JOINT_STATE, keys.BODY_STATE):
        shuffled.set(key, base_td.get(key)[other])
    rows[PERMUTATION_ROW] = _per_leg(_loc(policy, shuffled) - base)
    meta[PERMUTATION_ROW] = {"kind": "state", "leg": None}
    return {"rows": rows, "perturbations": meta, "summary": summarize(rows, meta)}


def summarize(rows: Mapping[str, Mapping[str, float]], meta: Mapping[str, Mapping]) -> dict:
    """For every row that perturbs one leg: that leg's own response, the mean over the other
    legs, the sensor-noise row's mean over those same legs, and the ratio of the two (> 1:
    the description moves the other legs more than sensor noise does)."""
    out = {}
    noise = rows.get(SENSOR_NOISE_ROW)
    for name, m in meta.items():
        leg = m.get("leg")
        if leg is None:
            continue
        others = [g for g in LEG_NAMES if g != leg]
        entry = {
            "leg": leg,
            "own_leg": rows[name][leg],
            "other_legs": sum(rows[name][g] for g in others) / len(others),
        }
        if noise is not None:
            ref = sum(noise[g] for g in others) / len(others)
            entry["sensor_noise_other_legs"] = ref
            entry["other_legs_over_sensor_noise"] = entry["other_legs"] / ref if ref else None
        out[name] = entry
    return out


def rollout_plan(states: int, envs: int, every: int) -> tuple[int, int]:
    """(envs, control steps) that yield at least ``states`` states, one every ``every`` steps
    from each of at most ``envs`` envs."""
    _check_count("states", states)
    _check_count("envs", envs)
    _check_count("every", every)
    num_envs = min(envs, states)
    return num_envs, every * -(-states // num_envs)


def checkpoint_sensitivity(
    checkpoint: str | Path,
    states: int,
    *,
    envs: int = 64,
    every: int = 30,
    seed: int = 0,
    tick: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """:func:`description_sensitivity` of a PPO checkpoint's policy on ``states`` states from
    ``min(envs, states)`` envs of the policy's own env config, one kept every ``every``
    steps, with the protocol (checkpoint path and md5, seed, states, commit) added."""
    path = Path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint={str(checkpoint)!r}: no such file")
    num_envs, steps = rollout_plan(states, envs, every)
    policy, state = load_policy(path)
    env_cfg = state["config"].get("env")
    samples = collect_states(policy, env_cfg, num_envs, steps, every, seed, tick=tick)[:states]
    out = description_sensitivity(policy, samples, env_cfg=env_cfg, seed=seed)
    protocol = {
        "checkpoint": str(checkpoint),
        "checkpoint_md5": file_md5(path),
        "seed": seed,
        "states": samples.numel(),
        "envs": num_envs,
        "steps": steps,
        "every": every,
        "commit": git_commit(),
    }
    return {"protocol": protocol, **out}


__all__ = [
    "DESCRIPTION_PERTURBATIONS",
    "PERMUTATION_ROW",
    "SENSOR_NOISE_ROW",
    "STATE_KEYS",
    "checkpoint_sensitivity",
    "collect_states",
    "description_sensitivity",
    "perturbed_descriptions",
    "rollout_plan",
    "summarize",
]
