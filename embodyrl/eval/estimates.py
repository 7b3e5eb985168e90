"""The ``adaptive`` description probe: an adaptive policy (history -> adapter -> frozen URMA)
evaluated on the same trials as the Oracle and No Adaptation, and its estimates against the
truth.

The adaptive policy reads a :class:`~embodyrl.adaptation.HistoryWindow`, so its envs get one
appended (only its envs: the Oracle and No Adaptation envs are built exactly as before). An
:class:`EstimateProbe` after the policy compares what the adapter wrote under
``keys.ESTIMATE`` with the env's true description (which the policy itself never reads) and
writes per-step errors under ``("eval_estimate", ...)``; :func:`estimate_metrics` turns them
into per-trial sums over the steps before the failure, and :func:`summarize_estimates` into
pooled numbers: the RMSE of every joint column the adapter estimates (description units),
of the paper's four (``ADAPTABLE_COLUMNS``) together, and the trunk-mass error in kg.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torchrl.envs import Transform

from embodyrl.adaptation import FEATURE_NAMES, HistoryWindow
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.envs import Go2EnvConfig
from embodyrl.envs.description import (
    ADAPTABLE_COLUMNS,
    ESTIMABLE_COLUMNS,
    MASS_SCALE,
    column_indices,
)
from embodyrl.eval.descriptions import ADAPTIVE
from embodyrl.keys import (
    BODY_DESCRIPTION,
    EST_BODY_DESCRIPTION,
    EST_JOINT_PARAMS,
    JOINT_DESCRIPTION,
)
from embodyrl.modules.adapters import saved_config
from embodyrl.modules.adaptive_policy import load_adaptive_policy

ERRORS = "eval_estimate"
"""Sub-key of the per-step estimate errors; eval-only."""
JOINT_SQ = (ERRORS, "joint_sq")  # [N, P]: squared error, mean over joints, per estimated column
MASS_KG = (ERRORS, "mass_kg")  # [N, 1]: estimated - true trunk-mass offset (kg)
COLUMNS = tuple(ESTIMABLE_COLUMNS)  # every column an adapter may estimate, in table order


class EstimateProbe(TensorDictModuleBase):
    """Per-step errors of the adapter's estimates against the true description (see module
    docstring); runs after the policy, so it cannot change an action."""

    in_keys = [JOINT_DESCRIPTION, BODY_DESCRIPTION, EST_BODY_DESCRIPTION]
    out_keys = [MASS_KG]

    def __init__(self, explicit: bool, columns=tuple(ADAPTABLE_COLUMNS)) -> None:
        super().__init__()
        self.explicit = explicit
        if explicit:
            self.in_keys = [*self.in_keys, EST_JOINT_PARAMS]
            self.out_keys = [MASS_KG, JOINT_SQ]
        self.register_buffer("columns", torch.tensor(column_indices(columns)))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        mass = tensordict.get(EST_BODY_DESCRIPTION) - tensordict.get(BODY_DESCRIPTION)
        tensordict.set(MASS_KG, (mass * MASS_SCALE).float())
        if self.explicit:
            truth = tensordict.get(JOINT_DESCRIPTION).index_select(-1, self.columns)
            err = tensordict.get(EST_JOINT_PARAMS) - truth
            tensordict.set(JOINT_SQ, err.square().mean(-2).float())
        return tensordict


@dataclass
class AdaptiveProbe:
    """An adaptive policy, the history window its adapter was trained with and the joint
    columns it estimates (explicit adapters)."""

    policy: TensorDictModuleBase
    window: Callable[[], Transform]
    explicit: bool
    columns: tuple[str, ...] = tuple(ADAPTABLE_COLUMNS)

    def fed(self) -> TensorDictModuleBase:
        """The policy followed by its :class:`EstimateProbe`."""
        return TensorDictSequential(self.policy, EstimateProbe(self.explicit, self.columns))

    @property
    def keys(self) -> tuple:
        """The per-step keys a rollout must keep for :func:`estimate_metrics`."""
        return (MASS_KG, JOINT_SQ) if self.explicit else (MASS_KG,)


def load_adaptive_probe(
    policy_checkpoint: str | Path,
    adapter_checkpoint: str | Path,
    env_cfg: dict | None,
    *,
    body: str = "estimate",
) -> tuple[AdaptiveProbe, dict]:
    """(the probe, ``{"policy": state, "adapter": state}``) from the two checkpoints.

    The window uses the feature names and scales recorded in the adapter checkpoint (those of
    its dataset); features other than this code's, or scales other than those of the env the
    policy is evaluated in (``env_cfg``), are a ``ValueError`` naming both. A checkpoint that
    records no features (made outside ``train_adapter``) is taken to use the env's.
    """
    actor, states = load_adaptive_policy(policy_checkpoint, adapter_checkpoint, body=body)
    adapter = states["adapter"]
    features = adapter.get("features") or {}
    if list(features.get("names", FEATURE_NAMES)) != list(FEATURE_NAMES):
        raise ValueError(
            f"adapter {adapter_checkpoint} was trained on features {features['names']}; this "
            f"HistoryWindow computes {list(FEATURE_NAMES)}"
        )
    env = dataclass_from_dict(Go2EnvConfig, env_cfg, "env")
    here = {"action_scale": env.action_scale, "joint_pos_scale": env.obs_scales.joint_pos}
    recorded = {k: float(features.get(k, v)) for k, v in here.items()}
    if recorded != here:
        raise ValueError(
            f"adapter {adapter_checkpoint} was trained on features scaled with {recorded}, but "
            f"policy {policy_checkpoint}'s env uses {here}"
        )
    window = int(adapter["adapter_config"]["window"])
    explicit = adapter["adapter_config"]["representation"] == "explicit"
    columns = saved_config(adapter).columns
    probe = AdaptiveProbe(actor, lambda: HistoryWindow(window, **recorded), explicit, columns)
    return probe, states


def estimate_metrics(
    steps: TensorDict, fail_step: torch.Tensor, columns=tuple(ADAPTABLE_COLUMNS)
) -> TensorDict:
    """Per-trial sums [N] over the steps before the failure: ``est_steps`` (how many),
    ``est_mass_sq`` / ``est_mass_abs`` / ``est_mass_sum`` (kg^2, kg, kg) and, for an explicit
    adapter, ``est_sq_<col>`` for each of its ``columns`` (each step's mean over joints)."""
    n, t = steps.batch_size
    counted = (torch.arange(t).expand(n, t) < fail_step.unsqueeze(1)).float()
    mass = steps.get(MASS_KG)[..., 0] * counted
    out = {
        "est_steps": counted.sum(1),
        "est_mass_sq": mass.square().sum(1),
        "est_mass_abs": mass.abs().sum(1),
        "est_mass_sum": mass.sum(1),
    }
    if JOINT_SQ in steps.keys(include_nested=True):
        sq = steps.get(JOINT_SQ) * counted.unsqueeze(-1)
        for i, name in enumerate(columns):
            out[f"est_sq_{name}"] = sq[..., i].sum(1)
    return TensorDict(out, batch_size=[n])


def summarize_estimates(per_trial: TensorDict) -> dict[str, Any]:
    """Pooled over every counted step of every trial: ``estimate_rmse`` (the paper's four joint
    columns together, description units; comparable between adapters whatever else they
    estimate) and ``estimate_rmse_<col>`` per estimated column, ``trunk_mass_rmse_kg``,
    ``trunk_mass_abs_error_kg``, ``trunk_mass_bias_kg`` (estimated - true); empty when no step
    counted (every trial failed at once)."""
    steps = per_trial["est_steps"].sum().item()
    if steps == 0:
        return {}

    def pooled(key: str) -> float:
        return per_trial[key].sum().item() / steps

    out = {
        "trunk_mass_rmse_kg": pooled("est_mass_sq") ** 0.5,
        "trunk_mass_abs_error_kg": pooled("est_mass_abs"),
        "trunk_mass_bias_kg": pooled("est_mass_sum"),
    }
    cols = {c: pooled(f"est_sq_{c}") for c in COLUMNS if f"est_sq_{c}" in per_trial}
    paper = [cols[c] for c in ADAPTABLE_COLUMNS if c in cols]
    if len(paper) == len(ADAPTABLE_COLUMNS):
        out["estimate_rmse"] = (sum(paper) / len(paper)) ** 0.5
    out.update({f"estimate_rmse_{name}": v**0.5 for name, v in cols.items()})
    return out


__all__ = [
    "ADAPTIVE",
    "AdaptiveProbe",
    "EstimateProbe",
    "estimate_metrics",
    "load_adaptive_probe",
    "summarize_estimates",
]
