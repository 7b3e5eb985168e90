"""The implicit policy: starts as the nominal policy told the canonical Go2, never reads the
description, reads every step of its history window, and round-trips through load_policy."""

from __future__ import annotations

import pytest
import torch

from embodyrl import keys
from embodyrl.checkpoint import save_checkpoint
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.eval.descriptions import probe_policy
from embodyrl.modules.implicit import (
    ImplicitConfig,
    implicit_config,
    is_implicit,
    load_actor_weights,
    make_implicit_actor,
)
from embodyrl.modules.loading import load_policy
from embodyrl.modules.urma import URMAConfig, make_urma_actor
from embodyrl.tasks.factory import make_env
from embodyrl.zoo import load_policy as zoo_policy

WINDOW = 6


@pytest.fixture(scope="module")
def nominal():
    return zoo_policy("nominal_policy")


@pytest.fixture(scope="module")
def rollout(nominal):
    """The nominal policy's last step of 8 on 3 randomised bodies, with the history window."""
    env = make_env(3, 0, {"history_window": WINDOW}, {"terms": {"joint_limit_scale": {}}})
    torch.manual_seed(0)
    with torch.no_grad():
        td = env.rollout(WINDOW + 2, nominal[0], break_when_any_done=False)
    env.close()
    return td[:, -1].exclude("next")


def implicit_from(nominal) -> torch.nn.Module:
    model = dataclass_from_dict(URMAConfig, nominal[1]["config"]["model"], "model")
    actor = make_implicit_actor(model, ImplicitConfig(window=WINDOW, hidden_sizes=(16,)))
    load_actor_weights(actor, nominal[0].state_dict())
    return actor.eval()


def loc(actor, td) -> torch.Tensor:
    with torch.no_grad():
        return actor(td.clone()).get(keys.LOC)


def scramble_history_encoder(actor, seed=1) -> None:
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in actor.named_parameters():
            if ".history." in name:
                p.copy_(torch.randn(p.shape, generator=g) * 0.3)


def test_init_from_nominal_copies_every_urma_weight_and_acts_as_nominal_told_canonical(
    nominal, rollout
):
    model = dataclass_from_dict(URMAConfig, nominal[1]["config"]["model"], "model")
    actor = make_implicit_actor(model, ImplicitConfig(window=WINDOW, hidden_sizes=(16,)))
    new = load_actor_weights(actor, nominal[0].state_dict())
    assert new and all(".history." in k for k in new)
    own = actor.state_dict()
    for name, value in nominal[0].state_dict().items():
        torch.testing.assert_close(own[name], value, rtol=0, atol=0)
    told_canonical = probe_policy(nominal[0], "nominal")
    torch.testing.assert_close(loc(actor.eval(), rollout), loc(told_canonical, rollout))


def test_a_mismatched_state_is_refused_naming_the_entries(nominal):
    small = make_implicit_actor(URMAConfig(latent_dim=8, mask_dim=8))
    with pytest.raises(RuntimeError, match="size mismatch for module.0.module.0.module.net"):
        load_actor_weights(small, nominal[0].state_dict())
    urma = make_urma_actor(URMAConfig(latent_dim=8, mask_dim=8))
    with pytest.raises(RuntimeError, match="Unexpected key.*history"):
        load_actor_weights(urma, small.state_dict())


def test_the_description_does_not_reach_the_action(nominal, rollout):
    actor = implicit_from(nominal)
    scramble_history_encoder(actor)
    assert keys.JOINT_DESCRIPTION not in actor.in_keys
    assert keys.BODY_DESCRIPTION not in actor.in_keys
    other = rollout.clone()
    other.set(keys.JOINT_DESCRIPTION, torch.rand_like(rollout.get(keys.JOINT_DESCRIPTION)))
    other.set(keys.BODY_DESCRIPTION, rollout.get(keys.BODY_DESCRIPTION) + 3.0)
    torch.testing.assert_close(loc(actor, other), loc(actor, rollout), rtol=0, atol=0)


def test_the_oldest_step_of_the_window_changes_the_action(nominal, rollout):
    actor = implicit_from(nominal)
    scramble_history_encoder(actor)
    assert rollout.get(keys.HISTORY).shape[-2] == WINDOW
    assert bool(rollout.get(keys.HISTORY_MASK)[:, 0].all())  # the oldest step is a real one
    older = rollout.clone()
    history = older.get(keys.HISTORY).clone()
    history[..., 0, :] += 1.0
    older.set(keys.HISTORY, history)
    assert not torch.allclose(loc(actor, older), loc(actor, rollout))
    # ... and a masked-out (pre-episode) step is read as "no step", whatever it holds.
    masked = older.clone()
    masked.get(keys.HISTORY_MASK)[:, 0] = False
    cleared = rollout.clone()
    cleared.get(keys.HISTORY_MASK)[:, 0] = False
    torch.testing.assert_close(loc(actor, masked), loc(actor, cleared), rtol=0, atol=0)


def test_a_window_of_another_length_is_refused(nominal):
    actor = implicit_from(nominal)
    env = make_env(2, 0, {"history_window": WINDOW + 4})
    td = env.reset()
    env.close()
    with pytest.raises(ValueError, match="env.history_window must match"):
        actor(td)


def test_load_policy_rebuilds_the_implicit_actor_from_its_run_config(nominal, rollout, tmp_path):
    actor = implicit_from(nominal)
    scramble_history_encoder(actor)
    config = {
        "model": nominal[1]["config"]["model"],
        "implicit": {"hidden_sizes": [16]},
        "env": {"history_window": WINDOW},
    }
    save_checkpoint(tmp_path / "policy.pt", {"actor": actor.state_dict(), "config": config})
    loaded, _ = load_policy(tmp_path / "policy.pt")
    assert is_implicit(loaded) and not is_implicit(nominal[0])
    torch.testing.assert_close(loc(loaded, rollout), loc(actor, rollout), rtol=0, atol=0)


@pytest.mark.parametrize(
    ("run_cfg", "message"),
    [
        ({"implicit": {}, "env": {}}, "env.history_window=None"),
        ({"implicit": {"window": 5}, "env": {"history_window": 5}}, "set env.history_window"),
        ({"implicit": [1], "env": {"history_window": 5}}, r"implicit=\[1\]"),
        ({"implicit": {"hidden_sizes": []}, "env": {"history_window": 5}}, "hidden_sizes=\\[\\]"),
        ({"implicit": {"depth": 2}, "env": {"history_window": 5}}, "depth"),
    ],
)
def test_bad_implicit_settings_name_the_key(run_cfg, message):
    with pytest.raises(ValueError, match=message):
        implicit_config(run_cfg)


def test_a_urma_run_has_no_implicit_config():
    assert implicit_config({"env": {"history_window": 5}}) is None
    assert implicit_config({"implicit": {}, "env": {"history_window": 5}}).window == 5


@pytest.mark.parametrize("window", [0, 2.5, True])
def test_a_bad_history_window_is_refused_before_the_env_is_built(window):
    with pytest.raises(ValueError, match=f"history_window must be an integer >= 1, got {window}"):
        make_env(1, 0, {"history_window": window})
