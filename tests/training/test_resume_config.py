"""``config_for_resume``: the recipe's config of a resumed run is the checkpoint's."""

from __future__ import annotations

import pytest

from embodyrl.training.resume import check_resume_config, config_for_resume, flatten

SAVED = {
    "seed": 0,
    "num_envs": 8,
    "total_frames": 128,
    "resume": None,
    "init_from": "parent/latest.pt",
    "model": {"latent_dim": 16, "core_sizes": [32, 32]},
    "randomization": None,
    "logging": {"wandb_mode": "offline", "project": "embodyrl"},
}
# What Hydra composes for ``resume=x.pt`` and no preset: the recipe defaults.
DEFAULTS = {
    **SAVED,
    "num_envs": 1024,
    "total_frames": 30_000_000,
    "init_from": None,
    "model": {"latent_dim": 32, "core_sizes": [256, 128, 64]},
    "resume": "x.pt",
}


def test_resume_alone_restores_the_checkpoints_config():
    cfg = config_for_resume(DEFAULTS, SAVED, ["resume=x.pt"])
    assert cfg["num_envs"] == 8 and cfg["model"] == SAVED["model"]
    assert cfg["resume"] == "x.pt" and cfg["init_from"] is None  # lineage lives in the state
    assert cfg["total_frames"] == 128


def test_resumable_overrides_apply():
    logging = {**SAVED["logging"], "wandb_mode": "disabled"}
    requested = {**DEFAULTS, "total_frames": 640, "logging": logging}
    overrides = ["resume=x.pt", "total_frames=640", "logging.wandb_mode=disabled"]
    cfg = config_for_resume(requested, SAVED, overrides)
    assert cfg["total_frames"] == 640 and cfg["logging"]["wandb_mode"] == "disabled"
    assert cfg["num_envs"] == 8


def test_an_override_that_repeats_the_runs_value_is_accepted():
    requested = {**DEFAULTS, "num_envs": 8}
    assert config_for_resume(requested, SAVED, ["resume=x.pt", "num_envs=8"])["num_envs"] == 8


@pytest.mark.parametrize(
    "override, requested, message",
    [
        ("num_envs=16", {"num_envs": 16}, "num_envs=16 differs from the run's num_envs=8"),
        (
            "model.latent_dim=64",
            {"model": {"latent_dim": 64, "core_sizes": [32, 32]}},
            "model.latent_dim=64 differs from the run's model.latent_dim=16",
        ),
        ("+randomization.x=1", {"randomization": {"x": 1}}, "randomization.x=1 differs"),
        ("preset=nominal", {"num_envs": 1024}, "num_envs=1024 differs from the run's num_envs=8"),
    ],
)
def test_changing_overrides_are_refused_naming_key_and_both_values(override, requested, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")) as e:
        requested = {**SAVED, **requested, "resume": "x.pt"}
        config_for_resume(requested, SAVED, ["resume=x.pt", override])
    assert "Only these may change on resume: checkpoint.every" in str(e.value)


def test_check_ignores_resumable_keys_and_lineage():
    check_resume_config(SAVED, {**SAVED, "total_frames": 1, "resume": "y.pt", "init_from": None})
    assert flatten({"a": {"b": 1, "c": {}}}) == {"a.b": 1, "a.c": {}}
