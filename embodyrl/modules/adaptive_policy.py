"""The adaptive policy: history -> adapter -> frozen URMA, one ``ProbabilisticActor``.

It never reads the true description: the adapter writes its estimates under
``keys.ESTIMATE`` (the ``EST_*`` keys of :mod:`embodyrl.keys`), the fixed structural descriptors and
the columns the adapter does not estimate (velocity limit; the PD gains unless its ``columns``
name them) come from the canonical Go2 model, and the
frozen E_lat / D_act run on copies of the base policy's modules re-keyed to those estimates.
The base policy's parameters are frozen (``requires_grad=False``); the adapter's stay as
they were, so PPO (``ClipPPOLoss``) can fine-tune the adapter through the frozen policy.

    policy, _ = load_policy("artifacts/base_policy/policy.pt")
    adapter, _ = load_adapter("runs/adapter_sl/<run>/best.pt")
    actor = make_adaptive_policy(policy, adapter)   # reads keys.HISTORY, HISTORY_MASK, states
"""

from __future__ import annotations

import copy
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Composite
from torchrl.modules import ProbabilisticActor

from embodyrl.envs.body import Embodiment
from embodyrl.envs.description import ADAPTABLE_COLUMNS, column_indices, describe
from embodyrl.io import file_sha256
from embodyrl.keys import (
    ACTION,
    BODY_STATE,
    EST_BODY_DESCRIPTION,
    EST_JOINT_DESCRIPTION,
    EST_JOINT_LATENT,
    EST_JOINT_PARAMS,
    FED_BODY_DESCRIPTION,
    JOINT_STATE,
    LOC,
    SCALE,
)
from embodyrl.modules.adapters import Adapter, go2_structure, load_adapter
from embodyrl.modules.loading import load_policy
from embodyrl.modules.urma import split_actor


def canonical_description() -> tuple[torch.Tensor, torch.Tensor]:
    """The nominal Go2's (joint description [J, 13], body description [1])."""
    joint, body = describe(Embodiment.go2(1), go2_structure())
    return joint[0], body[0]


def canonical_joint_description() -> torch.Tensor:
    """The nominal Go2's joint description [J, 13]: the fixed columns an explicit estimate
    is completed with."""
    return canonical_description()[0]


class ExplicitDescription(nn.Module):
    """Estimated columns ``[..., J, len(columns)]`` -> full joint description ``[..., J, 13]``
    (``canonical``'s values in every column not estimated)."""

    def __init__(self, canonical: torch.Tensor, columns=tuple(ADAPTABLE_COLUMNS)) -> None:
        super().__init__()
        self.register_buffer("canonical", canonical.clone())
        self.register_buffer("columns", torch.tensor(column_indices(columns)))

    def forward(self, params: torch.Tensor) -> torch.Tensor:
        base = self.canonical.expand(*params.shape[:-1], self.canonical.shape[-1])
        return base.index_copy(-1, self.columns, params.to(base.dtype))


class CanonicalBody(nn.Module):
    """The canonical Go2's body description, broadcast to the batch of ``like`` [..., 1]."""

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("value", canonical_description()[1].clone())

    def forward(self, like: torch.Tensor) -> torch.Tensor:
        return self.value.expand(*like.shape[:-1], self.value.shape[-1]).to(like.dtype)


#: What the frozen policy is told about the body: the adapter's estimate, or the canonical
#: Go2's (an ablation: the joint estimates alone).
BODY_SOURCES = ("estimate", "nominal")


def _adapter_net(adapter: TensorDictModule) -> Adapter:
    net = getattr(adapter, "module", None)
    if not isinstance(net, Adapter):
        raise TypeError(f"adapter must be a TensorDictModule from make_adapter, got {adapter!r}")
    return net


def _frozen(module: nn.Module) -> nn.Module:
    module = copy.deepcopy(module).eval()
    return module.requires_grad_(False)


def make_adaptive_policy(
    policy: ProbabilisticActor, adapter: TensorDictModule, *, body: str = "estimate"
) -> ProbabilisticActor:
    """history -> ``adapter`` -> frozen copy of ``policy``, as one ProbabilisticActor.

    ``policy`` is a URMA actor (``make_urma_actor`` / ``load_policy``), left untouched;
    ``adapter`` a module from :func:`~embodyrl.modules.adapters.make_adapter`. An explicit
    adapter's estimate is completed into a full description and encoded by the frozen E_lat;
    a latent adapter's estimate goes to the frozen decoder directly (E_lat skipped).
    ``body="nominal"`` feeds the canonical Go2's body description instead of the adapter's
    trunk-mass estimate (written to ``FED_BODY_DESCRIPTION``; the estimate is still logged).
    """
    if body not in BODY_SOURCES:
        raise ValueError(f"body={body!r}; allowed: {list(BODY_SOURCES)}")
    net = _adapter_net(adapter)
    encoder, core = split_actor(policy)
    core_net = _frozen(core.module)
    body_key = EST_BODY_DESCRIPTION if body == "estimate" else FED_BODY_DESCRIPTION
    latent_in = [EST_JOINT_LATENT, body_key, JOINT_STATE, BODY_STATE]
    steps: list[TensorDictModule] = [adapter]
    if body == "nominal":
        steps.append(
            TensorDictModule(
                CanonicalBody(), in_keys=[EST_BODY_DESCRIPTION], out_keys=[FED_BODY_DESCRIPTION]
            )
        )
    estimates = [EST_BODY_DESCRIPTION, EST_JOINT_LATENT]
    if net.cfg.representation == "explicit":
        if encoder is None:
            raise ValueError("an explicit adapter needs a policy with its description encoder")
        steps += [
            TensorDictModule(
                ExplicitDescription(canonical_joint_description(), net.cfg.columns),
                in_keys=[EST_JOINT_PARAMS],
                out_keys=[EST_JOINT_DESCRIPTION],
            ),
            # Estimated rows are all distinct: run E_lat's MLP without its row grouping.
            TensorDictModule(
                _frozen(encoder.module.net),
                in_keys=[EST_JOINT_DESCRIPTION],
                out_keys=[EST_JOINT_LATENT],
            ),
        ]
        estimates += [EST_JOINT_PARAMS, EST_JOINT_DESCRIPTION]
    elif net.cfg.latent_dim != core_net.cfg.latent_dim:
        raise ValueError(
            f"latent adapter predicts {net.cfg.latent_dim}-dim latents but the policy's "
            f"decoder takes latent_dim={core_net.cfg.latent_dim}"
        )
    steps.append(TensorDictModule(core_net, in_keys=latent_in, out_keys=[LOC, SCALE]))
    module = TensorDictSequential(*steps, selected_out_keys=[LOC, SCALE, *estimates])
    prob = policy.module[-1]
    spec = policy.spec[ACTION] if isinstance(policy.spec, Composite) else None
    return ProbabilisticActor(
        module,
        in_keys=[LOC, SCALE],
        out_keys=[ACTION],
        spec=spec,
        distribution_class=prob.distribution_class,
        distribution_kwargs=dict(prob.distribution_kwargs),
        return_log_prob=True,
    )


def load_adaptive_policy(
    policy_checkpoint: str | Path, adapter_checkpoint: str | Path, *, body: str = "estimate"
) -> tuple[ProbabilisticActor, dict]:
    """(the adaptive policy in eval mode, ``{"policy": state, "adapter": state}``).

    A latent adapter must have been trained on the latents of this very policy (checked by
    the policy checkpoint's SHA-256 recorded in the adapter checkpoint).
    """
    policy, policy_state = load_policy(policy_checkpoint)
    adapter, adapter_state = load_adapter(adapter_checkpoint)
    trained_on = adapter_state.get("base_policy", {}).get("sha256")
    if adapter.module.cfg.representation == "latent" and trained_on:
        given = file_sha256(policy_checkpoint)
        if given != trained_on:
            raise ValueError(
                f"latent adapter {adapter_checkpoint} was trained on the latents of base policy "
                f"sha256 {trained_on}, but {policy_checkpoint} has sha256 {given}"
            )
    actor = make_adaptive_policy(policy, adapter, body=body).eval()
    return actor, {"policy": policy_state, "adapter": adapter_state}
