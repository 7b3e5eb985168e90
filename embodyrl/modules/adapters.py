"""Embodiment adapters: per-joint history -> estimate of the body (the paper's f_exp, f_lat).

``[B, J, T, 8]`` history (+ ``[B, T]`` mask) -> per-joint embedding (F) -> temporal encoder
over T (``lstm``, ``gru``, ``mlp`` or ``transformer``) -> a Transformer over the joint axis
(each joint token also carries an embedding of its fixed structure: anchor and axis from the
robot model, so joints are told apart without a fixed joint count) -> a per-joint head and a
global head (mean over joints).

Representations:
* ``explicit``: per joint the description columns ``columns`` (by default the paper's
  ``ADAPTABLE_COLUMNS``: nominal, torque limit, range min, range max; ``kp`` and ``kd`` may be
  added, ``ESTIMABLE_COLUMNS``), in description units, and the body description;
* ``latent``: per joint the base policy's E_lat latent (``latent_dim``) and the body description;
  by default (``latent_target="adaptable"``, the paper's) the latent of the true ``columns``
  completed with the canonical Go2's values, with ``"full"`` that of the whole true description.

Targets are learnt normalised: the module holds per-(joint, channel) mean and std buffers
(set from the training set by :meth:`Adapter.set_target_stats`) and returns estimates in the
targets' own units; :meth:`Adapter.normalised` gives the raw network output for the loss.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from embodyrl.checkpoint import load_checkpoint
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.envs.description import ADAPTABLE_COLUMNS, check_columns, joint_structure
from embodyrl.keys import (
    EST_BODY_DESCRIPTION,
    EST_JOINT_LATENT,
    EST_JOINT_PARAMS,
    HISTORY,
    HISTORY_MASK,
)
from embodyrl.modules.layers import mlp

REPRESENTATIONS = ("explicit", "latent")
#: What a latent adapter's target is the frozen E_lat of: the truth in its ``columns`` with the
#: canonical Go2's values elsewhere (the paper: "the latent embedding of ground-truth explicit
#: adaptable parameters"), or the whole true description (PD gains included).
LATENT_TARGETS = ("adaptable", "full")
ENCODERS = ("lstm", "gru", "mlp", "transformer")
STD_FLOOR = 1e-3  # a target channel that barely varies is not blown up by its tiny std


@dataclass
class AdapterConfig:
    """Sizes of an adapter. Defaults are sized to train on 2 CPU cores; the paper's F = 128
    is ``configs/adapter_sl/paper.yaml``."""

    representation: str = "explicit"
    encoder: str = "lstm"
    window: int = 20
    num_features: int = 8
    embed_dim: int = 32  # F
    joint_layers: int = 2  # Transformer layers over the joint axis
    heads: int = 4
    temporal_layers: int = 1  # for the transformer temporal encoder
    head_hidden: int = 64
    latent_dim: int = 32  # d_z of the base policy (latent representation only)
    structure_dim: int = 6
    # the true joint-description columns the estimate carries: explicit, its outputs in this
    # order; latent with latent_target="adaptable", the columns its target latent encodes
    columns: tuple[str, ...] = tuple(ADAPTABLE_COLUMNS)
    latent_target: str = "adaptable"  # latent only: LATENT_TARGETS

    def __post_init__(self) -> None:
        if self.representation not in REPRESENTATIONS:
            raise ValueError(
                f"representation {self.representation!r} is not one of {list(REPRESENTATIONS)}"
            )
        if self.encoder not in ENCODERS:
            raise ValueError(f"encoder {self.encoder!r} is not one of {list(ENCODERS)}")
        for name in ("window", "num_features", "embed_dim", "joint_layers", "heads", "latent_dim",
                     "temporal_layers", "head_hidden", "structure_dim"):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"adapter {name} must be an integer >= 1, got {value!r}")
        self.columns = check_columns(self.columns, "adapter.columns")
        if self.latent_target not in LATENT_TARGETS:
            raise ValueError(
                f"latent_target {self.latent_target!r} is not one of {list(LATENT_TARGETS)}"
            )
        if self.embed_dim % self.heads:
            raise ValueError(f"embed_dim {self.embed_dim} must be divisible by heads {self.heads}")

    @property
    def joint_out_dim(self) -> int:
        return len(self.columns) if self.representation == "explicit" else self.latent_dim


def _transformer(dim: int, heads: int, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(
        dim, heads, dim_feedforward=2 * dim, dropout=0.0, batch_first=True, norm_first=True
    )
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class TemporalEncoder(nn.Module):
    """``[B, T, F]`` embedded steps (+ ``[B, T]`` mask) -> ``[B, F]``, one of ``ENCODERS``."""

    def __init__(self, cfg: AdapterConfig) -> None:
        super().__init__()
        self.kind, f = cfg.encoder, cfg.embed_dim
        if self.kind == "lstm":
            self.net = nn.LSTM(f, f, batch_first=True)
        elif self.kind == "gru":
            self.net = nn.GRU(f, f, batch_first=True)
        elif self.kind == "mlp":
            self.net = mlp(cfg.window * f, (f, f), activate_last=False)
        else:
            self.position = nn.Parameter(torch.zeros(cfg.window, f))
            nn.init.normal_(self.position, std=0.02)
            self.net = _transformer(f, cfg.heads, cfg.temporal_layers)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        if self.kind in ("lstm", "gru"):
            out, _ = self.net(x)
            return out[:, -1]  # the newest step has seen the whole window
        if self.kind == "mlp":
            return self.net(x.flatten(-2))
        # Padded steps are keys nobody attends to; the newest step is always valid.
        out = self.net(x + self.position, src_key_padding_mask=~mask)
        return out[:, -1]


class Adapter(nn.Module):
    """The adaptation module ``f``: history -> (per-joint estimate, body description)."""

    def __init__(self, cfg: AdapterConfig, structure: torch.Tensor) -> None:
        super().__init__()
        if structure.dim() != 2 or structure.shape[-1] != cfg.structure_dim:
            raise ValueError(
                f"structure must be [J, {cfg.structure_dim}], got {tuple(structure.shape)}"
            )
        self.cfg = cfg
        f, j, p = cfg.embed_dim, structure.shape[0], cfg.joint_out_dim
        self.register_buffer("structure", structure.clone().float())
        # + 1 input: the mask flag, so padded (zero) steps are told from measured zeros.
        self.embed = nn.Sequential(nn.Linear(cfg.num_features + 1, f), nn.ELU())
        self.temporal = TemporalEncoder(cfg)
        self.joint_token = nn.Linear(cfg.structure_dim, f)
        self.joints = _transformer(f, cfg.heads, cfg.joint_layers)
        self.joint_head = mlp(f, (cfg.head_hidden, p), activate_last=False, last_gain=1.0)
        self.global_head = mlp(f, (cfg.head_hidden, 1), activate_last=False, last_gain=1.0)
        self.register_buffer("joint_mean", torch.zeros(j, p))
        self.register_buffer("joint_std", torch.ones(j, p))
        self.register_buffer("body_mean", torch.zeros(1))
        self.register_buffer("body_std", torch.ones(1))

    def set_target_stats(self, joint: torch.Tensor, body: torch.Tensor) -> None:
        """Normalisers from training targets ``joint`` [M, J, P] and ``body`` [M, 1]."""
        self.joint_mean.copy_(joint.mean(0))
        self.joint_std.copy_(joint.std(0).clamp_min(STD_FLOOR))
        self.body_mean.copy_(body.mean(0))
        self.body_std.copy_(body.std(0).clamp_min(STD_FLOOR))

    def check_input(self, history: torch.Tensor, mask: torch.Tensor) -> None:
        j, t, k = self.structure.shape[0], self.cfg.window, self.cfg.num_features
        if history.shape[-3:] != (j, t, k) or mask.shape[-1] != t:
            raise ValueError(
                f"adapter expects history [..., {j}, {t}, {k}] and mask [..., {t}], got "
                f"{tuple(history.shape)} and {tuple(mask.shape)}"
            )

    def normalised(
        self, history: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Raw outputs in normalised target units: ``[..., J, P]`` and ``[..., 1]``."""
        self.check_input(history, mask)
        lead, (j, t) = history.shape[:-3], history.shape[-3:-1]
        m = mask.to(history.dtype).unsqueeze(-2).unsqueeze(-1).expand(*lead, j, t, 1)
        x = self.embed(torch.cat([history * m, m], dim=-1))
        x = x.reshape(-1, t, x.shape[-1])
        step_mask = mask.unsqueeze(-2).expand(*lead, j, t).reshape(-1, t)
        tokens = self.temporal(x, step_mask).reshape(-1, j, x.shape[-1])
        tokens = self.joints(tokens + self.joint_token(self.structure))
        joint = self.joint_head(tokens).reshape(*lead, j, -1)
        body = self.global_head(tokens.mean(-2)).reshape(*lead, 1)
        return joint, body

    def forward(
        self, history: torch.Tensor, mask: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Estimates in target units: per-joint ``[..., J, P]``, body description ``[..., 1]``."""
        joint, body = self.normalised(history, mask)
        return joint * self.joint_std + self.joint_mean, body * self.body_std + self.body_mean


def go2_structure() -> torch.Tensor:
    """The Go2's fixed per-joint descriptors [J, 6] (anchor, axis) from the robot model."""
    from embodyrl.robots.go2.model import build_model

    return joint_structure(build_model())


def make_adapter(cfg: AdapterConfig | None = None, structure: torch.Tensor | None = None):
    """The adapter as a TensorDictModule: ``history``, ``history_mask`` -> its estimate keys
    (``EST_JOINT_PARAMS`` or ``EST_JOINT_LATENT``, and ``EST_BODY_DESCRIPTION``)."""
    cfg = cfg or AdapterConfig()
    net = Adapter(cfg, go2_structure() if structure is None else structure)
    joint_key = EST_JOINT_PARAMS if cfg.representation == "explicit" else EST_JOINT_LATENT
    return TensorDictModule(
        net, in_keys=[HISTORY, HISTORY_MASK], out_keys=[joint_key, EST_BODY_DESCRIPTION]
    )


def config_dict(cfg: AdapterConfig) -> dict:
    """``cfg`` as plain values, tuples as lists (as in a YAML config or JSON)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}


def adapter_state(adapter: TensorDictModule | Adapter) -> dict:
    """What an adapter checkpoint must hold to rebuild it: config and weights (plain values
    and tensors only, so ``torch.load(weights_only=True)`` reads it; tuples as lists, as in
    JSON)."""
    net = adapter if isinstance(adapter, Adapter) else adapter.module
    return {"adapter_config": config_dict(net.cfg), "adapter": net.state_dict()}


def saved_config(state: dict) -> AdapterConfig:
    """The :class:`AdapterConfig` of an adapter checkpoint dict. Latent adapters saved before
    ``latent_target`` existed learnt the whole true description's latent (``"full"``)."""
    return dataclass_from_dict(
        AdapterConfig, {"latent_target": "full", **state["adapter_config"]}, "adapter_config"
    )


def load_adapter(checkpoint: str | Path) -> tuple[TensorDictModule, dict]:
    """(the checkpoint's adapter in eval mode, the checkpoint dict)."""
    state = load_checkpoint(checkpoint)
    missing = [k for k in ("adapter", "adapter_config") if k not in state]
    if missing:
        raise ValueError(f"{checkpoint} is not an adapter checkpoint (no {missing} entries)")
    cfg = saved_config(state)
    adapter = make_adapter(cfg, structure=state["adapter"]["structure"])
    adapter.module.load_state_dict(state["adapter"])
    return adapter.eval(), state
