"""URMA: Unified Robot Morphology Architecture (Bohlinger et al. 2024), as used by the
cross-embodiment base policy.

Layout (shapes: ``...`` any leading batch dims, ``J`` joints, ``D`` description size,
``L`` latent size ``d_z``):

* ``DescriptionEncoder`` (E_lat): per-joint description ``[..., J, D] -> [..., J, L]``.
  The same latent feeds the attention mask and the action decoder, so a latent predicted
  by an adapter can replace the description (the paper's "latent representation").
* ``JointEncoder``: mask ``softmax(tanh(MLP(latent)) / tau)`` over the mask dims, value
  ``ELU(Linear(joint_state))``, feature ``sum_j outer(mask_j, value_j)`` flattened.
  Joints meet only through this sum, so any number of joints works.
* ``URMAActorCore``: core MLP over ``[feature, body_state, body_description]``, then a
  per-joint decoder over ``[core, stop_grad(value_j), latent_j]`` gives the action mean;
  the action log-std is a linear function of the latent (embodiment-dependent,
  state-independent), clamped to the configured bounds.
* ``URMACritic``: its own encoders, then an MLP over
  ``[feature, body_state, body_description, privileged]`` to one value.

TensorDict keys come from :mod:`embodyrl.keys`; input sizes default to the env's own
constants (:func:`URMAConfig.for_env` reads them from an observation spec).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import torch
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torch.nn import functional as F
from torchrl.data import Bounded, Composite, TensorSpec
from torchrl.modules import IndependentNormal, ProbabilisticActor, TanhNormal, ValueOperator

from embodyrl import keys
from embodyrl.envs.description import BODY_DESC_DIM, JOINT_DESC_DIM
from embodyrl.envs.observation import (
    BODY_STATE_DIM,
    JOINT_STATE_DIM,
    PREV_ACTION_COLUMN,
    PRIVILEGED_DIM,
)
from embodyrl.modules.layers import HIDDEN_GAIN, mlp, orthogonal_linear, to_float32
from embodyrl.modules.unique_rows import UniqueRows, per_unique_row

# Short aliases of the shared keys, kept for existing imports.
JOINT_DESCRIPTION_KEY = keys.JOINT_DESCRIPTION
BODY_DESCRIPTION_KEY = keys.BODY_DESCRIPTION
JOINT_LATENT_KEY = keys.JOINT_LATENT
JOINT_STATE_KEY = keys.JOINT_STATE
BODY_STATE_KEY = keys.BODY_STATE
PRIVILEGED_KEY = keys.PRIVILEGED
LOC_KEY = keys.LOC
SCALE_KEY = keys.SCALE
ACTION_KEY = keys.ACTION
STATE_VALUE_KEY = keys.STATE_VALUE

ACTION_MEAN_GAIN = 0.01
LOG_STD_GAIN = 0.01  # small: the std starts near exp(init_log_std) for every description
VALUE_HEAD_GAIN = 1.0
TEMPERATURE_OFFSET = 0.015


def _check_sizes(key: str, value: Any) -> None:
    """A layer size (an int >= 1) or a non-empty tuple of them; else a ValueError naming it."""
    sizes = value if isinstance(value, tuple) else (value,)
    if not sizes or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in sizes):
        what = "a non-empty list of ints >= 1" if isinstance(value, tuple) else "an integer >= 1"
        raise ValueError(f"{key}={value!r} is not allowed: use {what}")


@dataclass
class URMAConfig:
    """Sizes and constants of the URMA actor and critic (input sizes: the env's)."""

    joint_desc_dim: int = JOINT_DESC_DIM
    body_desc_dim: int = BODY_DESC_DIM
    joint_state_dim: int = JOINT_STATE_DIM
    body_state_dim: int = BODY_STATE_DIM
    privileged_dim: int = PRIVILEGED_DIM
    latent_dim: int = 128  # d_z, per-joint description latent
    mask_dim: int = 64
    value_dim: int = 4
    core_sizes: tuple[int, ...] = (512, 256, 128)
    decoder_hidden: int = 128
    critic_sizes: tuple[int, ...] = (512, 256, 128)
    init_log_std: float = 0.0
    log_std_min: float = math.log(1e-8)
    log_std_max: float = math.log(2.0)
    layer_norm_eps: float = 1e-6
    init_temperature: float = 1.0  # tau = exp(p) + 0.015 starts here
    #: False: the actor's joint encoder sees each joint's position and velocity only, as the
    #: paper's policy does ("joint state (position and velocity)"); the previous-action column
    #: is zeroed (the critic still reads it), so weights load either way. Not a way to make the
    #: description matter: one step of position and velocity alone already names a locked leg
    #: (docs/base_policy.md, item 15).
    actor_previous_action: bool = True

    def __post_init__(self) -> None:
        self.core_sizes = tuple(self.core_sizes)
        self.critic_sizes = tuple(self.critic_sizes)
        for name in ("joint_desc_dim", "body_desc_dim", "joint_state_dim", "body_state_dim",
                     "privileged_dim", "latent_dim", "mask_dim", "value_dim", "decoder_hidden",
                     "core_sizes", "critic_sizes"):  # fmt: skip
            _check_sizes(f"model.{name}", getattr(self, name))
        if self.init_temperature <= TEMPERATURE_OFFSET:
            raise ValueError(f"init_temperature must exceed {TEMPERATURE_OFFSET}")
        if not self.log_std_min < self.log_std_max:
            raise ValueError("log_std_min must be below log_std_max")
        if not self.actor_previous_action and self.joint_state_dim <= PREV_ACTION_COLUMN:
            raise ValueError(
                f"actor_previous_action=False needs the previous action in joint-state column "
                f"{PREV_ACTION_COLUMN}, but joint_state_dim={self.joint_state_dim}"
            )

    @staticmethod
    def input_sizes(observation_spec: Composite) -> dict[str, int]:
        """The input-size fields, read from an env's observation spec."""
        return {
            "joint_desc_dim": observation_spec[keys.JOINT_DESCRIPTION].shape[-1],
            "body_desc_dim": observation_spec[keys.BODY_DESCRIPTION].shape[-1],
            "joint_state_dim": observation_spec[keys.JOINT_STATE].shape[-1],
            "body_state_dim": observation_spec[keys.BODY_STATE].shape[-1],
            "privileged_dim": observation_spec[keys.PRIVILEGED].shape[-1],
        }

    @classmethod
    def for_env(cls, observation_spec: Composite, **overrides) -> URMAConfig:
        """A config whose input sizes are read from an env's observation spec."""
        return cls(**{**cls.input_sizes(observation_spec), **overrides})

    @property
    def joint_feature_dim(self) -> int:
        return self.mask_dim * self.value_dim


class DescriptionEncoder(nn.Module):
    """E_lat: per-joint ``Linear(D, L) -> LayerNorm -> ELU -> Linear(L, L)``, run once per
    distinct description in the batch."""

    def __init__(self, cfg: URMAConfig):
        super().__init__()
        self.net = mlp(
            cfg.joint_desc_dim,
            (cfg.latent_dim, cfg.latent_dim),
            activate_last=False,
            last_gain=HIDDEN_GAIN,
            eps=cfg.layer_norm_eps,
        )

    def forward(self, joint_description: torch.Tensor) -> torch.Tensor:
        return per_unique_row(self.net, joint_description, row_dims=2)


class JointEncoder(nn.Module):
    """Attention-style aggregation over joints: ``sum_j outer(mask_j, value_j)``."""

    def __init__(self, cfg: URMAConfig):
        super().__init__()
        self.mask_head = mlp(
            cfg.latent_dim,
            (cfg.mask_dim, cfg.mask_dim),
            activate_last=False,
            last_gain=HIDDEN_GAIN,
            eps=cfg.layer_norm_eps,
        )
        self.value_head = nn.Sequential(
            orthogonal_linear(cfg.joint_state_dim, cfg.value_dim), nn.ELU()
        )
        # tau = exp(p) + 0.015, p chosen so tau starts at init_temperature.
        self.log_temperature = nn.Parameter(
            torch.tensor(math.log(cfg.init_temperature - TEMPERATURE_OFFSET))
        )

    @property
    def temperature(self) -> torch.Tensor:
        return self.log_temperature.exp() + TEMPERATURE_OFFSET

    def mask(self, joint_latent: torch.Tensor) -> torch.Tensor:
        """``[..., J, L] -> [..., J, M]``, each joint's mask sums to 1 over M."""
        logits = torch.tanh(self.mask_head(joint_latent))
        return torch.softmax(logits / self.temperature, dim=-1)

    def forward(
        self, joint_latent: torch.Tensor, joint_state: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns (feature ``[..., M * V]``, per-joint value ``[..., J, V]``)."""
        return self.aggregate(per_unique_row(self.mask, joint_latent, row_dims=2), joint_state)

    def aggregate(
        self, mask: torch.Tensor, joint_state: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``forward`` given the mask ``[..., J, M]``."""
        value = self.value_head(joint_state)
        # [..., M, J] @ [..., J, V] = sum over joints of outer(mask_j, value_j).
        feature = torch.matmul(mask.transpose(-1, -2), value.to(mask.dtype))
        return feature.flatten(-2), value


class URMAActorCore(nn.Module):
    """Action decoder D_act: (joint latent, body description, states) -> (loc, scale)."""

    def __init__(self, cfg: URMAConfig):
        super().__init__()
        self.cfg = cfg
        self.joint_encoder = JointEncoder(cfg)
        core_in = cfg.joint_feature_dim + cfg.body_state_dim + cfg.body_desc_dim
        self.core = mlp(core_in, cfg.core_sizes, activate_last=True, eps=cfg.layer_norm_eps)
        decoder_in = cfg.core_sizes[-1] + cfg.value_dim + cfg.latent_dim
        self.decoder = mlp(
            decoder_in,
            (cfg.decoder_hidden, 1),
            activate_last=False,
            last_gain=ACTION_MEAN_GAIN,
            eps=cfg.layer_norm_eps,
        )
        self.log_std_head = orthogonal_linear(cfg.latent_dim, 1, gain=LOG_STD_GAIN)
        nn.init.constant_(self.log_std_head.bias, cfg.init_log_std)
        keep = torch.ones(cfg.joint_state_dim)
        if not cfg.actor_previous_action:
            keep[PREV_ACTION_COLUMN] = 0.0
        # Not persistent: checkpoints with and without the previous action have the same entries.
        self.register_buffer("joint_state_keep", keep, persistent=False)

    def log_std(self, joint_latent: torch.Tensor) -> torch.Tensor:
        """Per-joint action log-std ``[..., J]`` (float32), from the latent only."""
        raw = to_float32(self.log_std_head(joint_latent).squeeze(-1))
        return raw.clamp(self.cfg.log_std_min, self.cfg.log_std_max)

    def forward(
        self,
        joint_latent: torch.Tensor,
        body_description: torch.Tensor,
        joint_state: torch.Tensor,
        body_state: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        # Everything that depends on the latent alone runs once per distinct embodiment.
        unique = UniqueRows(joint_latent, row_dims=2)
        mask = unique.expand(self.joint_encoder.mask(unique.rows))
        if not self.cfg.actor_previous_action:
            joint_state = joint_state * self.joint_state_keep.to(joint_state.dtype)
        feature, value = self.joint_encoder.aggregate(mask, joint_state)
        core_out = self.core(torch.cat([feature, body_state, body_description], dim=-1))
        # Stop-grad on the value branch: the decoder does not shape the value encoder.
        hidden = self._decoder_first_layer(core_out, value.detach(), unique)
        for layer in list(self.decoder)[1:]:
            hidden = layer(hidden)
        loc = to_float32(hidden.squeeze(-1))
        scale = unique.expand(self.log_std(unique.rows)).exp()
        return loc, scale

    def _decoder_first_layer(
        self, core_out: torch.Tensor, value: torch.Tensor, latent: UniqueRows
    ) -> torch.Tensor:
        """The decoder's first Linear on ``[core, value_j, latent_j]`` per joint, computed as
        the sum of its column blocks: the core part once per sample (not per joint), the
        latent part once per distinct embodiment. Same weights, same result."""
        first = self.decoder[0]
        w_core, w_value, w_latent = first.weight.split(
            [core_out.shape[-1], value.shape[-1], latent.rows.shape[-1]], dim=1
        )
        per_sample = F.linear(core_out, w_core, first.bias).unsqueeze(-2)
        per_latent = latent.expand(F.linear(latent.rows, w_latent))
        return per_sample + F.linear(value, w_value) + per_latent


class URMACritic(nn.Module):
    """State-value network with its own description and joint encoders."""

    def __init__(self, cfg: URMAConfig):
        super().__init__()
        self.cfg = cfg
        self.description_encoder = DescriptionEncoder(cfg)
        self.joint_encoder = JointEncoder(cfg)
        head_in = (
            cfg.joint_feature_dim + cfg.body_state_dim + cfg.body_desc_dim + cfg.privileged_dim
        )
        self.head = mlp(
            head_in,
            (*cfg.critic_sizes, 1),
            activate_last=False,
            last_gain=VALUE_HEAD_GAIN,
            eps=cfg.layer_norm_eps,
        )

    def forward(
        self,
        joint_description: torch.Tensor,
        body_description: torch.Tensor,
        joint_state: torch.Tensor,
        body_state: torch.Tensor,
        privileged: torch.Tensor,
    ) -> torch.Tensor:
        unique = UniqueRows(joint_description, row_dims=2)
        latent = self.description_encoder.net(unique.rows)  # rows are distinct: no regrouping
        mask = unique.expand(self.joint_encoder.mask(latent))
        feature, _ = self.joint_encoder.aggregate(mask, joint_state)
        x = torch.cat([feature, body_state, body_description, privileged], dim=-1)
        return to_float32(self.head(x))


# --------------------------------------------------------------------------- builders

ACTOR_CORE_IN_KEYS = [JOINT_LATENT_KEY, BODY_DESCRIPTION_KEY, JOINT_STATE_KEY, BODY_STATE_KEY]
CRITIC_IN_KEYS = [
    JOINT_DESCRIPTION_KEY,
    BODY_DESCRIPTION_KEY,
    JOINT_STATE_KEY,
    BODY_STATE_KEY,
    PRIVILEGED_KEY,
]


def _distribution(distribution: str, spec: TensorSpec | None) -> tuple[type, dict]:
    if distribution == "normal":
        return IndependentNormal, {}
    if distribution == "tanh_normal":
        low, high = -1.0, 1.0
        if isinstance(spec, Composite):
            spec = spec.get(ACTION_KEY, None)
        if isinstance(spec, Bounded):
            low, high = spec.space.low, spec.space.high
        return TanhNormal, {"low": low, "high": high}
    raise ValueError(f"unknown distribution {distribution!r}; use 'normal' or 'tanh_normal'")


def _probabilistic_actor(
    module: TensorDictModuleBase,
    distribution_class: type,
    distribution_kwargs: dict,
    spec: TensorSpec | None,
) -> ProbabilisticActor:
    return ProbabilisticActor(
        module,
        in_keys=[LOC_KEY, SCALE_KEY],
        out_keys=[ACTION_KEY],
        spec=spec,
        distribution_class=distribution_class,
        distribution_kwargs=distribution_kwargs,
        return_log_prob=True,
    )


def make_description_encoder(cfg: URMAConfig) -> TensorDictModule:
    """E_lat as a TensorDictModule: joint description -> joint latent."""
    return TensorDictModule(
        DescriptionEncoder(cfg), in_keys=[JOINT_DESCRIPTION_KEY], out_keys=[JOINT_LATENT_KEY]
    )


def make_actor_core(cfg: URMAConfig) -> TensorDictModule:
    """D_act as a TensorDictModule: joint latent, body description, states -> loc, scale."""
    return TensorDictModule(
        URMAActorCore(cfg), in_keys=list(ACTOR_CORE_IN_KEYS), out_keys=[LOC_KEY, SCALE_KEY]
    )


def make_urma_actor(
    cfg: URMAConfig | None = None,
    distribution: str = "normal",
    spec: TensorSpec | None = None,
    keep_latent: bool = False,
) -> ProbabilisticActor:
    """The URMA policy: ``ProbabilisticActor(TensorDictSequential(E_lat, D_act))``.

    Reads the description and state keys, writes ``loc``, ``scale``, ``action`` and
    ``action_log_prob``. ``distribution`` is ``"normal"`` (IndependentNormal) or
    ``"tanh_normal"`` (TanhNormal, bounded by ``spec`` when it is a ``Bounded`` spec,
    else [-1, 1]). The intermediate ``("embodiment", "joint_latent")`` is dropped from the
    output (it would cost J * L floats per stored step) unless ``keep_latent``.
    """
    cfg = cfg or URMAConfig()
    dist_cls, dist_kwargs = _distribution(distribution, spec)
    selected = [LOC_KEY, SCALE_KEY] + ([JOINT_LATENT_KEY] if keep_latent else [])
    module = TensorDictSequential(
        make_description_encoder(cfg), make_actor_core(cfg), selected_out_keys=selected
    )
    return _probabilistic_actor(module, dist_cls, dist_kwargs, spec)


def _find_td_module(root: nn.Module, cls: type) -> TensorDictModule | None:
    for sub in root.modules():
        if isinstance(sub, TensorDictModule) and isinstance(sub.module, cls):
            return sub
    return None


def split_actor(
    actor: ProbabilisticActor,
) -> tuple[TensorDictModule | None, TensorDictModule]:
    """(description encoder E_lat, actor core D_act) of a URMA actor.

    Both are the actor's own modules (shared parameters). The encoder is ``None`` for an
    actor built by ``make_latent_actor``.
    """
    core = _find_td_module(actor, URMAActorCore)
    if core is None:
        raise ValueError("not a URMA actor: no URMAActorCore inside")
    return _find_td_module(actor, DescriptionEncoder), core


def make_latent_actor(
    actor: ProbabilisticActor,
    latent_source: TensorDictModuleBase | None = None,
    keep_latent: bool = True,
) -> ProbabilisticActor:
    """A policy that skips E_lat and takes ``("embodiment", "joint_latent")`` directly.

    The returned actor shares ``actor``'s core (D_act) parameters and distribution. With
    ``latent_source`` (e.g. the latent adapter, a module writing
    ``("embodiment", "joint_latent")``, and optionally ``("embodiment", "body_description")``)
    it runs ``latent_source`` then the core; with ``None`` it reads the latent from the input
    tensordict. Freeze the base policy yourself (``requires_grad_(False)``) if needed.
    """
    _, core = split_actor(actor)
    prob = actor.module[-1]
    if latent_source is None:
        module: TensorDictModuleBase = core
    else:
        selected = [LOC_KEY, SCALE_KEY] + ([JOINT_LATENT_KEY] if keep_latent else [])
        module = TensorDictSequential(latent_source, core, selected_out_keys=selected)
    spec = actor.spec[ACTION_KEY] if isinstance(actor.spec, Composite) else None
    return _probabilistic_actor(
        module, prob.distribution_class, dict(prob.distribution_kwargs), spec
    )


def make_urma_critic(cfg: URMAConfig | None = None) -> ValueOperator:
    """The URMA value network as a ValueOperator writing ``state_value`` [..., 1]."""
    cfg = cfg or URMAConfig()
    return ValueOperator(URMACritic(cfg), in_keys=list(CRITIC_IN_KEYS), out_keys=[STATE_VALUE_KEY])
