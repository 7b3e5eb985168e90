"""Load a trained URMA policy from a PPO checkpoint, without the trainer around it."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import torch
from torch import nn
from torchrl.modules import ProbabilisticActor

from embodyrl.checkpoint import load_checkpoint
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.modules.implicit import implicit_config, make_actor
from embodyrl.modules.urma import URMAConfig


def load_policy(
    checkpoint: str | Path, *, trusted: bool = False
) -> tuple[ProbabilisticActor, dict]:
    """(the checkpoint's actor in eval mode, the checkpoint dict): URMA, or the implicit
    policy (:mod:`embodyrl.modules.implicit`) when its config sets ``implicit``.

    The checkpoint is read with the safe loader (:func:`embodyrl.checkpoint.load_checkpoint`);
    ``trusted=True`` is the explicit opt-in for old checkpoints that hold pickled objects.
    """
    state = load_checkpoint(checkpoint, trusted=trusted)
    if "actor" not in state or "config" not in state:
        raise ValueError(f"{checkpoint} is not a PPO checkpoint (no 'actor'/'config' entries)")
    model_cfg = dataclass_from_dict(URMAConfig, state["config"].get("model"), "model")
    actor = make_actor(model_cfg, implicit_config(state["config"]))
    actor.load_state_dict(state["actor"])
    actor.eval()
    return actor, state


def load_widening_inputs(module: nn.Module, state: Mapping[str, torch.Tensor]) -> list[str]:
    """Load ``state`` into ``module``, where a weight matrix may have grown input columns.

    Such a weight keeps its trained columns first and gets zeros for the new ones, so the
    module computes exactly what it did until it learns to use the new inputs (e.g. the
    critic given ``env.privileged_heading``: new inputs are appended at the end). Any other
    mismatch (missing or extra entries, other shapes) raises naming the entry. Returns the
    names of the widened weights.
    """
    own = module.state_dict()
    if set(own) != set(state):
        missing, extra = sorted(set(own) - set(state)), sorted(set(state) - set(own))
        raise ValueError(f"state does not fit the module: missing {missing}, unexpected {extra}")
    widened, merged = [], {}
    for name, target in own.items():
        value = state[name]
        if value.shape == target.shape:
            merged[name] = value
            continue
        grew = (
            value.dim() == 2
            and target.dim() == 2
            and value.shape[0] == target.shape[0]
            and value.shape[1] < target.shape[1]
        )
        if not grew:
            raise ValueError(
                f"{name}: checkpoint shape {tuple(value.shape)} cannot become "
                f"{tuple(target.shape)} (only a weight's input columns may grow)"
            )
        wide = torch.zeros_like(target)
        wide[:, : value.shape[1]] = value
        merged[name] = wide
        widened.append(f"{name} {tuple(value.shape)} -> {tuple(target.shape)}")
    module.load_state_dict(merged)
    return widened
