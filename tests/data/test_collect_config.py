"""What a collection is made of, without rolling an env: the config's checks, the training
setup it inherits, the rows of a collector batch, the card's identity check."""

import json
import shutil

import pytest
import torch
from tensordict import TensorDict

from embodyrl.data import CollectConfig, Collection
from embodyrl.data.collect import step_rows, training_setup
from embodyrl.data.dataset import CARD, STORED_COLUMNS
from embodyrl.embodiment.terms import EMBODIMENT_TERMS, make_terms
from embodyrl.envs.description import ADAPTABLE_COLUMNS, JOINT_COLUMNS
from embodyrl.keys import BODY_DESCRIPTION, HISTORY, JOINT_DESCRIPTION, STEP_COUNT
from embodyrl.tasks.band import EvaluationBand
from tests.data.conftest import tiny_config

TINY_ENV = {"episode_length": 10}


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("policy", "expert", r"^policy 'expert' is not one of \['oracle', 'adaptive'\]$"),
        ("exploration", "greedy", r"^exploration 'greedy' is not one of \['deterministic', 'rand"),
        ("trajectories", 0, r"^trajectories must be an integer >= 1, got 0$"),
        ("trajectories", "abc", r"^trajectories must be an integer >= 1, got 'abc'$"),
        ("steps", 2.5, r"^steps must be an integer >= 1, got 2.5$"),
        ("num_envs", -2, r"^num_envs must be an integer >= 1, got -2$"),
        ("batch_steps", 0, r"^batch_steps must be an integer >= 1, got 0$"),
        ("nuisance_terms", "narrow", r"^nuisance_terms 'narrow' is not 'band' \(the evaluation"),
    ],
)
def test_a_bad_config_value_is_named(field, value, message):
    with pytest.raises(ValueError, match=message):
        CollectConfig(**{field: value})


@pytest.mark.parametrize(
    ("grid", "message"),
    [
        ({"bogus": 1}, r"unknown config keys \['bogus'\] in grid \(grid.bogus=1\)"),
        ({"trunk_mass_offsets": [-50]}, r"grid.trunk_mass_offsets=\[-50.0\]: .*\[1.0, 50.0\]"),
        ({"joint_limit_scales": [1.5]}, r"joint-limit scale 1.5 lies outside \[0, 1\]"),
    ],
)
def test_a_bad_grid_is_named_before_the_policy_loads_or_a_file_is_written(tmp_path, grid, message):
    cfg = CollectConfig(
        grid=grid, base_policy=str(tmp_path / "missing.pt"), out_dir=str(tmp_path / "d")
    )
    with pytest.raises(ValueError, match=message):  # not the missing policy's error
        Collection(cfg)
    assert not (tmp_path / "d").exists()


def test_the_smallest_config_and_each_policy_and_exploration_are_allowed():
    one = {"trajectories": 1, "steps": 1, "num_envs": 1, "batch_steps": 1}
    assert CollectConfig(**one).steps == 1
    assert CollectConfig(policy="adaptive", adapter="a.pt", exploration="random").adapter == "a.pt"


def test_the_training_setup_is_the_base_policys_with_the_overrides_and_no_grid_terms():
    trained = {"env": {"episode_length": 500, "action_scale": 0.3},
               "randomization": {"terms": {"friction": [0.5, 1.0], "trunk_mass_offset": [-1, 2],
                                           "joint_limit_scale": [0, 1]}}}  # fmt: skip
    env, terms = training_setup({"config": trained}, CollectConfig(env={"episode_length": 10}))
    assert env == {"episode_length": 10, "action_scale": 0.3}
    assert terms == {"friction": [0.5, 1.0]}
    given = {"push": [0.0, 1.0], "joint_limit_scale": [0.2, 0.2]}
    env, terms = training_setup({"config": trained}, CollectConfig(nuisance_terms=given))
    assert env == trained["env"] and terms == {"push": [0.0, 1.0]}
    assert training_setup({}, CollectConfig()) == ({}, {})  # a policy with no recorded config
    nothing = {"config": {"env": None, "randomization": {"terms": None}}}
    assert training_setup(nothing, CollectConfig()) == ({}, {})


def test_band_nuisance_is_the_evaluation_bands_ranges_with_the_other_nuisance_off():
    trained = {"randomization": {"terms": {"friction": [0.5, 1.0]}}}
    _, terms = training_setup({"config": trained}, CollectConfig(nuisance_terms="band"))
    band = EvaluationBand()
    assert {k: tuple(v["range"]) for k, v in terms.items() if "range" in v} == {
        name: getattr(band, name) for name in band.ranges()
    }
    assert terms["push"] == {"enabled": False} and terms["gravity_offset"] == {"enabled": False}
    assert not set(terms) & set(EMBODIMENT_TERMS)  # the grid sets the body
    made = make_terms(terms)  # what the collection's randomisation draws from
    assert not made["gravity_offset"].enabled and not made["push"].enabled
    assert made["kp_scale"].range == (0.9, 1.1) and made["friction"].range == (0.7, 1.3)
    pushing = EvaluationBand(pushes=True).as_terms()
    assert pushing["push"] == {"enabled": True}


def test_step_rows_are_the_newest_frame_and_the_truth_of_the_state():
    n, t, j, latent = 2, 3, 12, 5
    joint = torch.randn(n, t, j, len(JOINT_COLUMNS))
    history = torch.randn(n, t, j, 4, 8)  # window 4
    batch = TensorDict(
        {
            STEP_COUNT: torch.arange(n * t).reshape(n, t, 1),
            HISTORY: history,
            JOINT_DESCRIPTION: joint,
            BODY_DESCRIPTION: torch.randn(n, t, 1),
            ("embodiment", "joint_limit_scale"): torch.rand(n, t, 4),
            ("embodiment", "trunk_mass_offset"): torch.randn(n, t, 1),
        },
        batch_size=[n, t],
    )
    weights = torch.randn(len(JOINT_COLUMNS), latent)
    rows = step_rows(batch, lambda desc: desc @ weights)
    assert rows.batch_size == (n, t)
    assert torch.equal(rows["step_count"], torch.arange(n * t).reshape(n, t))
    assert torch.equal(rows["features"], history[..., 3, :])
    stored = [JOINT_COLUMNS.index(c) for c in ("nominal", "torque_limit", "kp", "kd",
                                               "range_min", "range_max")]  # fmt: skip
    assert list(STORED_COLUMNS) == ["nominal", "torque_limit", "kp", "kd", "range_min", "range_max"]
    assert torch.equal(rows["joint_params"], joint[..., stored])
    assert torch.equal(rows["joint_latent"], joint @ weights)
    assert torch.equal(rows["body_description"], batch[BODY_DESCRIPTION])
    for name in ("joint_limit_scale", "trunk_mass_offset"):
        assert torch.equal(rows[name], batch["embodiment", name])


def _card_copy(tiny_dataset, tmp_path, **changes):
    """A folder holding only the tiny dataset's card, with ``changes`` made to it."""
    root = tmp_path / "copy"
    root.mkdir(parents=True)
    shutil.copy(tiny_dataset / CARD, root / CARD)
    card = json.loads((root / CARD).read_text())
    card.update(changes)
    (root / CARD).write_text(json.dumps(card))
    return root


def test_a_rerun_needs_the_same_stored_columns_and_base_policy(tiny_dataset, tmp_path):
    root = _card_copy(tiny_dataset, tmp_path, joint_param_columns=list(ADAPTABLE_COLUMNS))
    columns = r"\['nominal', 'torque_limit', 'range_min', 'range_max'\]"
    with pytest.raises(ValueError, match=rf"different \[\"joint_param_columns \({columns} on disk"):
        Collection(tiny_config(root, env=TINY_ENV))
    card = json.loads((tiny_dataset / CARD).read_text())
    other = {**card["base_policy"], "sha256": "ab" * 32}
    root = _card_copy(tiny_dataset, tmp_path / "b", base_policy=other)
    message = (
        r"holds a dataset made with different \['base_policy \(sha256 abababababab on disk\)'\];"
        " rerun with its settings to continue it, or pick a new out_dir$"
    )
    with pytest.raises(ValueError, match=message):
        Collection(tiny_config(root, env=TINY_ENV))
    root = _card_copy(tiny_dataset, tmp_path / "c")  # the same card: accepted
    assert Collection(tiny_config(root, env=TINY_ENV)).card["base_policy"] == card["base_policy"]
