"""The implicit end-to-end policy (the paper's model (i), after LocoFormer): a long interaction
history mapped straight to actions, with no description input and no estimate.

It is URMA with the description replaced by the history: ``HistoryLatent`` turns the
per-joint window of :class:`~embodyrl.adaptation.HistoryWindow` (``keys.HISTORY`` [N, J, T, 8]
and ``keys.HISTORY_MASK`` [N, T], the env's ``history_window`` steps) into the per-joint latent
``E_lat(canonical Go2) + residual(history_j)`` and feeds URMA's own action decoder D_act that
latent and the canonical Go2's body description. It never reads ``keys.JOINT_DESCRIPTION``
or ``keys.BODY_DESCRIPTION``; the critic is URMA's (privileged, as in training of the base
policy; it is not deployed).

Initialised from a URMA actor (``init_from`` the nominal policy) every weight of that actor
is copied: E_lat (``...module.0.module.net``, run on the canonical description, so it acts as
a learned per-joint embedding) and all of D_act (``...module.1.module``: joint encoder, core,
decoder, log-std head). Only the history encoder (``...module.0.module.history``) is new; its
last layer starts at zero, so the policy starts as the nominal policy told the canonical Go2.

    python recipes/ppo_urma.py preset=implicit          # trains it (configs/preset/implicit.yaml)
    actor, state = load_policy("runs/.../checkpoints/latest.pt")   # reads the window itself
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import TensorSpec
from torchrl.modules import ProbabilisticActor

from embodyrl import keys
from embodyrl.adaptation.features import NUM_FEATURES
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.modules.layers import mlp
from embodyrl.modules.urma import (
    DescriptionEncoder,
    URMAActorCore,
    URMAConfig,
    _distribution,
    _probabilistic_actor,
    make_urma_actor,
)

__all__ = [
    "HistoryLatent",
    "ImplicitConfig",
    "implicit_config",
    "is_implicit",
    "load_actor_weights",
    "make_actor",
    "make_implicit_actor",
]

#: The implicit actor's input keys: the history window and the current states, nothing else.
IMPLICIT_IN_KEYS = [keys.HISTORY, keys.HISTORY_MASK]
#: Name of the history encoder inside ``HistoryLatent`` (the entries a URMA actor lacks).
HISTORY_PART = ".history."


@dataclass
class ImplicitConfig:
    """The history encoder: ``window`` steps (the env's ``history_window``) of
    ``features`` per joint and step, through an MLP of ``hidden_sizes`` to the latent."""

    window: int = 50
    features: int = NUM_FEATURES
    hidden_sizes: tuple[int, ...] = (256, 128)

    def __post_init__(self) -> None:
        self.hidden_sizes = tuple(self.hidden_sizes)
        for name in ("window", "features"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"implicit.{name}={value!r} is not allowed: use an integer >= 1")
        sizes = self.hidden_sizes
        if not sizes or any(isinstance(s, bool) or not isinstance(s, int) or s < 1 for s in sizes):
            raise ValueError(
                f"implicit.hidden_sizes={list(sizes)!r} is not allowed: use a non-empty list of "
                "integers >= 1"
            )


def implicit_config(run_cfg: Mapping[str, Any]) -> ImplicitConfig | None:
    """The implicit policy's config of a run config (``implicit:`` with the window from
    ``env.history_window``), or ``None`` for a URMA run (``implicit: null``)."""
    given = run_cfg.get("implicit")
    if given is None:
        return None
    if not isinstance(given, Mapping):
        raise ValueError(f"implicit={given!r} is not allowed: use a mapping or null")
    if "window" in given:
        raise ValueError("implicit.window is not a setting: set env.history_window")
    window = (run_cfg.get("env") or {}).get("history_window")
    if window is None:
        raise ValueError(
            "implicit is set but env.history_window=None: the implicit policy reads the "
            "history window, set env.history_window (e.g. 50 = 1 s at 50 Hz)"
        )
    return dataclass_from_dict(ImplicitConfig, {**given, "window": window}, "implicit")


class HistoryLatent(nn.Module):
    """(history [..., J, T, F], mask [..., T]) -> (per-joint latent [..., J, L], canonical body
    description [..., 1]); see the module docstring."""

    def __init__(self, cfg: URMAConfig, implicit: ImplicitConfig) -> None:
        super().__init__()
        # Imported here: adaptive_policy imports the loader, which imports this module.
        from embodyrl.modules.adaptive_policy import canonical_description

        joint, body = canonical_description()
        self.implicit = implicit
        self.net = DescriptionEncoder(cfg).net  # E_lat's layout: a URMA actor's weights load
        self.history = mlp(
            implicit.window * (implicit.features + 1),
            (*implicit.hidden_sizes, cfg.latent_dim),
            activate_last=False,
            last_gain=0.0,  # the residual starts at zero
            eps=cfg.layer_norm_eps,
        )
        # Not persistent: the canonical Go2 is code, not a trained value.
        self.register_buffer("canonical_joint", joint.clone(), persistent=False)
        self.register_buffer("canonical_body", body.clone(), persistent=False)

    def forward(
        self, history: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        window, features = self.implicit.window, self.implicit.features
        if history.shape[-2:] != (window, features):
            raise ValueError(
                f"history has {tuple(history.shape[-2:])} (steps, features) per joint, the "
                f"policy was built for ({window}, {features}): env.history_window must match"
            )
        steps = mask.to(history.dtype).unsqueeze(-2).unsqueeze(-1)  # [..., 1, T, 1]
        steps = steps.expand(*history.shape[:-1], 1)
        x = torch.cat([history * steps, steps], dim=-1).flatten(-2)  # [..., J, T * (F + 1)]
        embedding = self.net(self.canonical_joint.to(x.dtype))  # [J, L]
        latent = embedding + self.history(x)
        body = self.canonical_body.expand(*history.shape[:-3], 1).to(latent.dtype)
        return latent, body


def make_implicit_actor(
    cfg: URMAConfig | None = None,
    implicit: ImplicitConfig | None = None,
    distribution: str = "normal",
    spec: TensorSpec | None = None,
) -> ProbabilisticActor:
    """``ProbabilisticActor(TensorDictSequential(HistoryLatent, D_act))``: reads the history
    window and the states, writes ``loc``, ``scale``, ``action`` and ``action_log_prob``."""
    cfg, implicit = cfg or URMAConfig(), implicit or ImplicitConfig()
    dist_cls, dist_kwargs = _distribution(distribution, spec)
    latent = TensorDictModule(
        HistoryLatent(cfg, implicit),
        in_keys=list(IMPLICIT_IN_KEYS),
        out_keys=[keys.IMPLICIT_JOINT_LATENT, keys.IMPLICIT_BODY_DESCRIPTION],
    )
    core = TensorDictModule(
        URMAActorCore(cfg),
        in_keys=[
            keys.IMPLICIT_JOINT_LATENT,
            keys.IMPLICIT_BODY_DESCRIPTION,
            keys.JOINT_STATE,
            keys.BODY_STATE,
        ],
        out_keys=[keys.LOC, keys.SCALE],
    )
    module = TensorDictSequential(latent, core, selected_out_keys=[keys.LOC, keys.SCALE])
    return _probabilistic_actor(module, dist_cls, dist_kwargs, spec)


def make_actor(
    cfg: URMAConfig, implicit: ImplicitConfig | None, spec: TensorSpec | None = None
) -> ProbabilisticActor:
    """The run's actor: URMA told its description, or the implicit policy."""
    if implicit is None:
        return make_urma_actor(cfg, spec=spec)
    return make_implicit_actor(cfg, implicit, spec=spec)


def is_implicit(actor: nn.Module) -> bool:
    return any(isinstance(m, HistoryLatent) for m in actor.modules())


def load_actor_weights(actor: ProbabilisticActor, state: Mapping[str, torch.Tensor]) -> list[str]:
    """Load ``state`` into ``actor``: strictly, except that an implicit actor given a URMA
    actor's state takes all of it and keeps its own history encoder (whose entries are
    returned). Any other mismatch raises naming the entries."""
    own = set(actor.state_dict())
    new = sorted(own - set(state))
    urma_into_implicit = (
        is_implicit(actor) and set(state) <= own and all(HISTORY_PART in k for k in new)
    )
    if not new or not urma_into_implicit:
        actor.load_state_dict(state)
        return []
    actor.load_state_dict(state, strict=False)
    return new
