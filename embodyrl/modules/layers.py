"""Small building blocks shared by the policy and value networks."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

HIDDEN_GAIN = math.sqrt(2.0)
"""Orthogonal-init gain of hidden layers (ELU/ReLU-style networks)."""


def orthogonal_linear(in_features: int, out_features: int, gain: float = HIDDEN_GAIN) -> nn.Linear:
    """A ``nn.Linear`` with orthogonal weights (``gain``) and zero bias."""
    layer = nn.Linear(in_features, out_features)
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)
    return layer


def mlp(
    in_features: int,
    sizes: Sequence[int],
    *,
    layer_norm_first: bool = True,
    activate_last: bool = True,
    last_gain: float = HIDDEN_GAIN,
    eps: float = 1e-6,
) -> nn.Sequential:
    """``Linear -> [LayerNorm] -> ELU -> Linear -> ELU -> ...``.

    ``layer_norm_first`` puts a LayerNorm after the first Linear only (the URMA layout).
    ``activate_last=False`` leaves the last Linear linear (a head); its init gain is ``last_gain``.
    """
    if len(sizes) == 0:
        raise ValueError("mlp needs at least one layer size")
    layers: list[nn.Module] = []
    width = in_features
    for i, size in enumerate(sizes):
        last = i == len(sizes) - 1
        gain = last_gain if last else HIDDEN_GAIN
        layers.append(orthogonal_linear(width, size, gain=gain))
        if last and not activate_last:
            break
        if i == 0 and layer_norm_first:
            layers.append(nn.LayerNorm(size, eps=eps))
        layers.append(nn.ELU())
        width = size
    return nn.Sequential(*layers)


def count_parameters(module: nn.Module, trainable_only: bool = True) -> int:
    """Number of (distinct) parameters in ``module``."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad or not trainable_only)


def to_float32(x: torch.Tensor) -> torch.Tensor:
    """Cast to float32 (outputs leave autocast regions in full precision)."""
    return x if x.dtype == torch.float32 else x.float()
