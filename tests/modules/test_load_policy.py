"""``load_policy``: a PPO checkpoint's actor rebuilt from its own config, read with the safe
loader unless ``trusted=True`` is asked for, and what it refuses named; a wrong adapter
named; the dtypes the adaptive policy's description parts give."""

from __future__ import annotations

import re
from fractions import Fraction

import pytest
import torch

from embodyrl.checkpoint import CheckpointError, save_checkpoint
from embodyrl.envs.description import ADAPTABLE_COLUMNS, column_indices
from embodyrl.modules import URMAConfig, make_urma_actor
from embodyrl.modules.adaptive_policy import (
    CanonicalBody,
    ExplicitDescription,
    canonical_joint_description,
    make_adaptive_policy,
)
from embodyrl.modules.loading import load_policy

SMALL = URMAConfig(latent_dim=8, mask_dim=4, core_sizes=(16,), decoder_hidden=8, critic_sizes=(16,))
MODEL = {"latent_dim": 8, "mask_dim": 4, "core_sizes": [16], "decoder_hidden": 8}


def actor_state() -> dict:
    torch.manual_seed(0)
    return make_urma_actor(SMALL).state_dict()


def test_a_pickled_object_is_refused_unless_trusted(tmp_path):
    """An old checkpoint holding a Python object (here a Fraction) needs a full unpickle."""
    path = tmp_path / "old.pt"
    state = actor_state()
    torch.save({"actor": state, "config": {"model": MODEL}, "note": Fraction(1, 3)}, path)
    with pytest.raises(CheckpointError, match="refusing to load checkpoint"):
        load_policy(path)
    actor, loaded = load_policy(path, trusted=True)
    assert loaded["note"] == Fraction(1, 3)
    torch.testing.assert_close(actor.state_dict(), state)


@pytest.mark.parametrize("missing", ["actor", "config"])
def test_a_checkpoint_without_actor_or_config_is_named(tmp_path, missing):
    path = tmp_path / "policy.pt"
    state = {"actor": actor_state(), "config": {"model": MODEL}}
    del state[missing]
    save_checkpoint(path, state)
    shown = f"{path} is not a PPO checkpoint (no 'actor'/'config' entries)"
    with pytest.raises(ValueError, match=re.escape(shown)):
        load_policy(path)


def test_an_unknown_model_key_is_named_under_model(tmp_path):
    path = tmp_path / "policy.pt"
    save_checkpoint(path, {"actor": actor_state(), "config": {"model": {**MODEL, "latnet": 8}}})
    with pytest.raises(ValueError, match=re.escape("in model (model.latnet=8)")):
        load_policy(path)


@pytest.mark.parametrize("adapter", [object(), torch.nn.Linear(2, 2)])
def test_make_adaptive_policy_names_a_wrong_adapter(adapter):
    with pytest.raises(TypeError, match="adapter must be a TensorDictModule from make_adapter"):
        make_adaptive_policy(make_urma_actor(SMALL), adapter)


def test_the_description_parts_keep_the_dtypes_they_meet():
    """A float64 estimate is written into the float32 canonical description (cast), and the
    canonical body takes the estimate's dtype."""
    canonical = canonical_joint_description()
    cols = list(ADAPTABLE_COLUMNS)
    params = torch.full((2, 12, len(cols)), 0.5, dtype=torch.float64)
    full = ExplicitDescription(canonical, cols)(params)
    assert full.dtype == torch.float32 and full.shape == (2, 12, canonical.shape[-1])
    assert bool((full[..., column_indices(cols)] == 0.5).all())
    body = CanonicalBody()(torch.zeros(3, 1, dtype=torch.float64))
    assert body.dtype == torch.float64 and body.shape == (3, 1)
