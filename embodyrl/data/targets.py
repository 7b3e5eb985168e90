"""The adapter's targets in a dataset batch, the supervised loss and the per-group errors.

Explicit representation: per joint ``joint_params`` [B, J, P] (the adapter's ``columns``, by
default the paper's nominal, torque limit, range min, range max; description units; the
dataset serves them in that order, ``select_columns``) and ``body_description``
[B, 1] (trunk-mass offset / MASS_SCALE). Latent representation: ``joint_latent`` [B, J, L]
(the frozen E_lat of the adaptable truth, :class:`AdaptableLatent`, by default; of the whole
true description as stored with ``latent_target="full"``) and the same body description. The
loss is the MSE (or L1, ``LOSSES``) of the adapter's normalised output against the normalised
targets (joint and body terms weighted equally); errors are reported per target group as RMSE,
normalised (what the loss sees, comparable to the paper's Table I) and in description units.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torch import nn

from embodyrl.data.dataset import BODY_TARGET, JOINT_PARAMS, LATENT_TARGET
from embodyrl.envs.description import check_columns
from embodyrl.keys import HISTORY, HISTORY_MASK
from embodyrl.modules.adapters import Adapter, AdapterConfig
from embodyrl.modules.adaptive_policy import ExplicitDescription, canonical_joint_description

BODY_GROUP = "trunk_mass"


class AdaptableLatent(nn.Module):
    """The paper's latent target: the frozen E_lat of the true ``columns`` completed with the
    canonical Go2's description (as an explicit adapter's estimate is completed), so the
    latent carries what the adapter is meant to identify and not the PD-gain draws.

    ``encoder``: E_lat's per-row network ([..., J, D] -> [..., J, L]); called with a dataset's
    stored ``joint_params`` [B, J, P] and their column names.
    """

    def __init__(self, encoder: nn.Module, columns: Sequence[str]) -> None:
        super().__init__()
        self.columns = check_columns(columns)
        self.encoder = encoder
        self.complete = ExplicitDescription(canonical_joint_description(), self.columns)

    def forward(self, params: torch.Tensor, stored: Sequence[str]) -> torch.Tensor:
        missing = [c for c in self.columns if c not in stored]
        if missing:
            raise ValueError(f"the latent target needs columns {missing}; the dataset has {stored}")
        picked = params[..., [list(stored).index(c) for c in self.columns]]
        return self.encoder(self.complete(picked))


def joint_target_key(representation: str) -> str:
    return JOINT_PARAMS if representation == "explicit" else LATENT_TARGET


def targets(batch: TensorDictBase, representation: str) -> tuple[torch.Tensor, torch.Tensor]:
    """(per-joint target [B, J, P], body target [B, 1]) of a dataset batch."""
    return batch.get(joint_target_key(representation)), batch.get(BODY_TARGET)


def groups(cfg: AdapterConfig) -> dict[str, slice]:
    """Target group name -> slice of the per-joint channels (the body is ``BODY_GROUP``)."""
    if cfg.representation == "explicit":
        return {name: slice(i, i + 1) for i, name in enumerate(cfg.columns)}
    return {LATENT_TARGET: slice(None)}


def normalised_errors(adapter: Adapter, batch: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """The adapter's errors in normalised target units: per joint [B, J, P], body [B, 1]."""
    joint, body = targets(batch, adapter.cfg.representation)
    pred_joint, pred_body = adapter.normalised(batch.get(HISTORY), batch.get(HISTORY_MASK))
    joint_n = (joint - adapter.joint_mean) / adapter.joint_std
    body_n = (body - adapter.body_mean) / adapter.body_std
    return pred_joint - joint_n, pred_body - body_n


#: Per-element penalties of a normalised error: ``mse`` (the paper's; its minimiser is the
#: posterior mean) and ``l1`` (the posterior median, which keeps to the likelier of two bodies
#: a window cannot tell apart instead of answering between them).
LOSSES = {"mse": lambda e: e.pow(2), "l1": lambda e: e.abs()}


def normalised_loss(adapter: Adapter, batch: TensorDictBase, kind: str = "mse") -> torch.Tensor:
    """The ``kind`` loss (:data:`LOSSES`) on normalised targets: mean over joint channels +
    mean over the body channel."""
    penalty = LOSSES[kind]
    err_joint, err_body = normalised_errors(adapter, batch)
    return penalty(err_joint).mean() + penalty(err_body).mean()


class GroupErrors:
    """Accumulates squared errors per target group over batches; ``rmse()`` reads them out."""

    def __init__(self, adapter: Adapter) -> None:
        self.adapter = adapter
        self.groups = groups(adapter.cfg)
        self.sums: dict[str, torch.Tensor] = {}
        self.counts: dict[str, int] = {}

    def _add(self, name: str, err: torch.Tensor) -> None:
        self.sums[name] = self.sums.get(name, 0.0) + err.pow(2).sum()
        self.counts[name] = self.counts.get(name, 0) + err.numel()

    @torch.no_grad()
    def add(self, batch: TensorDictBase) -> None:
        a = self.adapter
        err_joint_n, err_body_n = normalised_errors(a, batch)
        for name, cols in self.groups.items():
            self._add(f"{name}_norm", err_joint_n[..., cols])
            self._add(name, (err_joint_n * a.joint_std)[..., cols])
        self._add(f"{BODY_GROUP}_norm", err_body_n)
        self._add(BODY_GROUP, err_body_n * a.body_std)

    def rmse(self) -> dict[str, float]:
        """``{group: RMSE in description units, group_norm: normalised RMSE, all_norm}``."""
        out = {k: float((self.sums[k] / self.counts[k]).sqrt()) for k in self.sums}
        norm = [k for k in self.sums if k.endswith("_norm")]
        total = sum(float(self.sums[k]) for k in norm) / sum(self.counts[k] for k in norm)
        out["all_norm"] = total**0.5
        return out
