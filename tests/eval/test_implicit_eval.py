"""The paper evaluation runs the implicit model from ``implicit: <checkpoint>`` in its own
env (its history window), reports it as not trained without one, and refuses a checkpoint
that is not an implicit policy or whose episodes differ from the base policy's."""

from __future__ import annotations

import pytest
import yaml

from embodyrl.eval.paper.config import experiment_config
from embodyrl.eval.paper.run import make_setup, run_experiment
from embodyrl.paths import config_dir
from tests.eval.conftest import IMPLICIT_WINDOW


@pytest.fixture
def implicit_file(tmp_path, make_implicit):
    return make_implicit(tmp_path / "implicit.pt")


def hardware(**extra):
    spec = yaml.safe_load((config_dir() / "experiment" / "hardware.yaml").read_text())
    spec["smoke"] = {**spec["smoke"], "models": ["no_adaptation", "implicit"], **extra}
    return experiment_config(spec, "smoke")


def test_implicit_runs_from_its_checkpoint_in_its_own_env(implicit_file, tmp_path):
    cfg = hardware(implicit=str(implicit_file))
    setup = make_setup(cfg)
    assert setup.sources["implicit"] == str(implicit_file)
    assert setup.env_cfg_of("implicit")["history_window"] == IMPLICIT_WINDOW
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


def test_an_implicit_policy_with_other_episodes_is_refused(tmp_path, make_implicit):
    """Trained with 20-step episodes, it would end every trial after 0.4 s and count it survived."""
    short = make_implicit(tmp_path / "short.pt", episode_length=20)
    with pytest.raises(ValueError, match="episode_length=20, the base policy's 1000"):
        make_setup(hardware(implicit=str(short)))
