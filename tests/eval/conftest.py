"""A tiny untrained implicit policy for the evaluation tests."""

from __future__ import annotations

import pytest

from embodyrl.checkpoint import save_checkpoint
from embodyrl.modules.implicit import ImplicitConfig, make_implicit_actor
from embodyrl.modules.urma import URMAConfig
from embodyrl.zoo import load_policy

IMPLICIT_WINDOW = 4


def implicit_checkpoint(path, **env_overrides):
    """A tiny untrained implicit policy in the base policy's env plus a history window (and
    ``env_overrides``), saved at ``path`` as a training run's checkpoint would hold it."""
    env = {**load_policy("base_policy")[1]["config"]["env"], "history_window": IMPLICIT_WINDOW}
    env.update(env_overrides)
    model = {"latent_dim": 8, "mask_dim": 4, "core_sizes": [16], "decoder_hidden": 8}
    implicit = ImplicitConfig(IMPLICIT_WINDOW, hidden_sizes=(8,))
    actor = make_implicit_actor(URMAConfig(**model), implicit)
    config = {"model": model, "implicit": {"hidden_sizes": [8]}, "env": env}
    return save_checkpoint(path, {"actor": actor.state_dict(), "config": config})


@pytest.fixture
def make_implicit():
    return implicit_checkpoint
