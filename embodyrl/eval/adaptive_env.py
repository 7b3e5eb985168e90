"""Adaptation in a few lines: a base policy, an adapter and the env they belong in.

:func:`make_adaptive_env` returns the adaptive policy (history -> adapter -> frozen URMA), the
env it was trained for and the truth of that env's body, built the way the evaluation builds
them, so a user's own loop sees what the published numbers saw:

- the env uses **the policy's own training env config** (sensor noise, action scale,
  termination), read from its checkpoint;
- the body is **fixed by one condition** (e.g. ``"fr_leg_0.1"``) with **everything else
  nominal** (no nuisance draws, no randomisation), unless an evaluation ``band`` is given;
- the :class:`~embodyrl.adaptation.HistoryWindow` uses the window length and feature scales
  **recorded in the adapter checkpoint** (a mismatch with the policy's env is an error).

    setup = make_adaptive_env("base_policy", "adapter_explicit", condition="fr_leg_0.1")
    td = setup.env.rollout(100, setup.actor, break_when_any_done=False)
    est = setup.estimate(td[:, -1])          # {"range_min": [N, 12] rad, ..., "trunk_mass": [N] kg}
    print(est["range_max"][:, FR_CALF], setup.truth["range_max"][:, FR_CALF])

Explicit adapters write physical estimates; latent ones estimate no physical quantity (their
``estimate`` has the trunk mass only when the adapter predicts it, see
:attr:`AdaptiveSetup.explicit`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs import TransformedEnv
from torchrl.modules import ProbabilisticActor

from embodyrl.envs.description import (
    JOINT_COLUMNS,
    KD_SCALE,
    KP_SCALE,
    MASS_SCALE,
    TORQUE_SCALE,
    VELOCITY_SCALE,
)
from embodyrl.keys import (
    BODY_DESCRIPTION,
    EST_BODY_DESCRIPTION,
    EST_JOINT_PARAMS,
    JOINT_DESCRIPTION,
)
from embodyrl.robots.go2 import constants as go2
from embodyrl.tasks.band import EvaluationBand
from embodyrl.tasks.condition_env import make_condition_env
from embodyrl.tasks.conditions import Condition, parse_condition
from embodyrl.zoo import resolve

from .estimates import load_adaptive_probe

#: Physical unit and description-unit scale of each joint-description column an explicit
#: adapter may estimate: physical value = description value * scale.
COLUMN_UNITS: dict[str, tuple[str, float]] = {
    "nominal": ("rad", math.pi),
    "torque_limit": ("N m", TORQUE_SCALE),
    "velocity_limit": ("rad/s", VELOCITY_SCALE),
    "kp": ("N m/rad", KP_SCALE),
    "kd": ("N m s/rad", KD_SCALE),
    "range_min": ("rad", math.pi),
    "range_max": ("rad", math.pi),
}
#: Unit of the trunk mass the helpers report (absolute mass, not the offset).
TRUNK_MASS_UNIT = "kg"
#: Index of each joint by name (``"FR_calf"`` -> 5), the order of every ``[..., 12]`` tensor.
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(go2.JOINT_NAMES)}


def physical_columns(values: torch.Tensor, columns: tuple[str, ...]) -> dict[str, torch.Tensor]:
    """``values`` [..., J, len(columns)] in description units -> ``{column: [..., J]}`` in the
    units of :data:`COLUMN_UNITS`."""
    if values.shape[-1] != len(columns):
        raise ValueError(f"values have {values.shape[-1]} columns, expected {list(columns)}")
    unknown = [c for c in columns if c not in COLUMN_UNITS]
    if unknown:
        raise ValueError(f"columns {unknown} have no physical unit; known: {list(COLUMN_UNITS)}")
    return {c: values[..., i] * COLUMN_UNITS[c][1] for i, c in enumerate(columns)}


def trunk_mass_kg(body_description: torch.Tensor) -> torch.Tensor:
    """Body description [..., 1] -> absolute trunk mass [...] in kg."""
    return go2.TRUNK_MASS + body_description[..., 0] * MASS_SCALE


@dataclass
class AdaptiveSetup:
    """What :func:`make_adaptive_env` builds."""

    actor: ProbabilisticActor
    """The adaptive policy (eval mode); reads the history window, writes the action."""
    env: TransformedEnv
    """The condition's env with the adapter's history window appended."""
    truth: dict[str, torch.Tensor]
    """The true body: the estimated columns ``{column: [N, 12]}`` in physical units and
    ``"trunk_mass"`` [N] in kg."""
    columns: tuple[str, ...]
    """The joint columns the adapter estimates (explicit adapters; empty for latent ones)."""
    explicit: bool
    states: dict[str, Any]
    """``{"policy": checkpoint state, "adapter": checkpoint state}``."""

    def estimate(self, td: TensorDictBase) -> dict[str, torch.Tensor]:
        """The adapter's estimate in a tensordict the actor wrote (e.g. ``rollout[:, -1]``),
        in the units of :attr:`truth`."""
        out = {"trunk_mass": trunk_mass_kg(td.get(EST_BODY_DESCRIPTION).detach())}
        if self.explicit:
            out.update(physical_columns(td.get(EST_JOINT_PARAMS).detach(), self.columns))
        return out


def _truth(env: TransformedEnv, columns: tuple[str, ...]) -> dict[str, torch.Tensor]:
    td = env.reset()
    joint = td.get(JOINT_DESCRIPTION)
    picked = joint[..., [JOINT_COLUMNS.index(c) for c in columns]]
    out = physical_columns(picked, columns) if columns else {}
    out["trunk_mass"] = trunk_mass_kg(td.get(BODY_DESCRIPTION))
    return out


def make_adaptive_env(
    policy: str | Path,
    adapter: str | Path,
    condition: Condition | str | Mapping[str, Any] = "nominal_forward",
    *,
    num_envs: int = 16,
    seed: int = 0,
    band: EvaluationBand | None = None,
    nthread: int | None = None,
) -> AdaptiveSetup:
    """The adaptive policy of ``policy`` + ``adapter`` (shipped model names of
    :mod:`embodyrl.zoo`, e.g. ``"base_policy"`` and ``"adapter_explicit"``, or checkpoint
    paths) and ``num_envs``
    envs of ``condition`` (a condition name from ``configs/conditions``, a
    :class:`~embodyrl.tasks.conditions.Condition` or its mapping), ready for
    ``env.rollout(steps, actor)`` or a TorchRL collector. See the module docstring."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    policy, adapter = resolve(policy, "policy", "policy"), resolve(adapter, "adapter", "adapter")
    for what, path in (("policy", policy), ("adapter", adapter)):
        if not Path(path).is_file():
            raise FileNotFoundError(f"{what} checkpoint {str(path)!r} does not exist")
    if isinstance(condition, Mapping):
        condition = parse_condition(condition)
    policy_state = torch.load(policy, map_location="cpu", weights_only=True)
    env_cfg = policy_state.get("config", {}).get("env")
    probe, states = load_adaptive_probe(policy, adapter, env_cfg)
    env = make_condition_env(condition, num_envs, seed, env_cfg, band, nthread=nthread)
    columns = tuple(probe.columns) if probe.explicit else ()
    truth = _truth(env, columns)
    env.append_transform(probe.window())
    return AdaptiveSetup(probe.policy, env, truth, columns, probe.explicit, states)


__all__ = [
    "COLUMN_UNITS",
    "JOINT_INDEX",
    "TRUNK_MASS_UNIT",
    "AdaptiveSetup",
    "make_adaptive_env",
    "physical_columns",
    "trunk_mass_kg",
]
