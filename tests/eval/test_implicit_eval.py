"""The paper evaluation runs the implicit model from ``implicit: <checkpoint>`` in its own
env (its history window), reports it as not trained without one, and refuses a checkpoint
that is not an implicit policy."""

from __future__ import annotations

import pytest
import yaml

from embodyrl.checkpoint import save_checkpoint
from embodyrl.eval.paper.config import experiment_config
from embodyrl.eval.paper.run import make_setup, run_experiment
from embodyrl.modules.implicit import ImplicitConfig, make_implicit_actor
from embodyrl.modules.urma import URMAConfig
from embodyrl.paths import config_dir
from embodyrl.zoo import load_policy

WINDOW = 4


@pytest.fixture
def implicit_file(tmp_path):
    """A tiny untrained implicit policy, in the base policy's env plus a history window."""
    env = {**load_policy("base_policy")[1]["config"]["env"], "history_window": WINDOW}
    model = {"latent_dim": 8, "mask_dim": 4, "core_sizes": [16], "decoder_hidden": 8}
    actor = make_implicit_actor(URMAConfig(**model), ImplicitConfig(WINDOW, hidden_sizes=(8,)))
    config = {"model": model, "implicit": {"hidden_sizes": [8]}, "env": env}
    return save_checkpoint(
        tmp_path / "implicit.pt", {"actor": actor.state_dict(), "config": config}
    )


def hardware(**extra):
    spec = yaml.safe_load((config_dir() / "experiment" / "hardware.yaml").read_text())
    spec["smoke"] = {**spec["smoke"], "models": ["no_adaptation", "implicit"], **extra}
    return experiment_config(spec, "smoke")


def test_implicit_runs_from_its_checkpoint_in_its_own_env(implicit_file, tmp_path):
    cfg = hardware(implicit=str(implicit_file))
    setup = make_setup(cfg)
    assert setup.sources["implicit"] == str(implicit_file)
    assert setup.env_cfg_of("implicit")["history_window"] == WINDOW
    assert "history_window" not in (setup.env_cfg_of("no_adaptation") or {})
    results = run_experiment(setup, tmp_path / "out", {"experiment": "hardware"}, lambda _: None)
    for rows in results.values():
        assert rows["implicit"]["trials"] == cfg.trials and "status" not in rows["implicit"]
        assert rows["implicit"]["trials"] == rows["no_adaptation"]["trials"]


def test_without_a_checkpoint_implicit_is_not_trained(tmp_path):
    results = run_experiment(make_setup(hardware()), tmp_path, {"e": 1}, lambda _: None)
    assert all(rows["implicit"]["status"] == "not trained" for rows in results.values())
    assert all(rows["implicit"]["source_sha256"] == {} for rows in results.values())  # no file


def test_a_checkpoint_that_is_not_implicit_is_refused():
    with pytest.raises(ValueError, match="experiment.implicit='base_policy' is not an implicit"):
        make_setup(hardware(implicit="base_policy"))
    with pytest.raises(ValueError, match="experiment.implicit=''"):
        hardware(implicit="")
