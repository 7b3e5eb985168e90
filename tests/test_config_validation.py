"""Every bad training/recipe setting fails before the first env step, naming key, value and
what is allowed."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from embodyrl.training import ppo as ppo_mod
from embodyrl.training.config import TrainConfig
from embodyrl.training.ppo import PPOTrainer

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
QUICK = ["preset=smoke", "logging.wandb_mode=disabled", "threads=1"]


def make_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        return compose("ppo_urma", overrides=[*QUICK, *overrides])


BAD = [
    # (override, the key and value the message must name, the allowed values it must state)
    ("total_frames=0", "total_frames=0", "integer >= 1"),
    ("checkpoint.every=0", "checkpoint.every=0", "integer >= 1"),
    ("checkpoint.keep_last=0", "checkpoint.keep_last=0", "integer >= 1"),
    ("checkpoint.keep_every=0", "checkpoint.keep_every=0", "integer >= 1 or null"),
    ("ppo.epochs=0", "ppo.epochs=0", "integer >= 1"),
    ("ppo.minibatches=3", "ppo.minibatches=3", r"divisor of num_envs \* steps_per_env = 64"),
    ("ppo.clip_epsilon=-1", "ppo.clip_epsilon=-1", r"number in \(0.0, 1.0\]"),
    ("ppo.gamma=2", "ppo.gamma=2", r"number in \[0.0, 1.0\]"),
    ("ppo.lmbda=1.5", "ppo.lmbda=1.5", r"number in \[0.0, 1.0\]"),
    ("ppo.lr=0", "ppo.lr=0", r"number in \(0.0, inf\]"),
    ("ppo.max_lr=1e-6", "ppo.max_lr=1e-06", "number >= ppo.min_lr"),
    ("ppo.entropy_coeff=-0.1", "ppo.entropy_coeff=-0.1", r"number in \[0.0, inf\]"),
    ("ppo.lr_schedule=cosine", "ppo.lr_schedule='cosine'", "one of \\['adaptive'"),
    ("ppo.bf16_learn=maybe", "ppo.bf16_learn='maybe'", "one of \\['auto', True, False\\]"),
    ("+nmu_envs=4", "nmu_envs=4", "allowed: \\[.*'num_envs'"),
    ("+ppo.epoch=4", "ppo.epoch=4", "allowed: \\[.*'epochs'"),
    ("num_envs=abc", "num_envs='abc'", "integer >= 1"),
    ("num_envs=0", "num_envs=0", "integer >= 1"),
    ("steps_per_env=0", "steps_per_env=0", "integer >= 1"),
    ("seed=-1", "seed=-1", "integer >= 0"),
    ("seed=1.5", "seed=1.5", "integer >= 0"),
    ("threads=0", "threads=0", "integer >= 1 or null"),
    ("max_minutes=-5", "max_minutes=-5", "or null"),
    ("logging.wandb_mode=offlne", "logging.wandb_mode='offlne'", "one of \\['offline'"),
    ("blowup.warn_rate=0", "blowup.warn_rate=0", r"number in \(0.0, 1.0\]"),
    ("blowup.fail_after=-1", "blowup.fail_after=-1", "integer >= 0"),
    ("init_from=a.pt", "init_from='a.pt'", "null when resume is given"),
    ("model.latent_dim=-1", "model.latent_dim=-1", "an integer >= 1"),
    ("model.mask_dim=2.5", "model.mask_dim=2.5", "an integer >= 1"),
    ("model.core_sizes=[0]", r"model.core_sizes=\(0,\)", "a non-empty list of ints >= 1"),
    ("model.critic_sizes=[]", r"model.critic_sizes=\(\)", "a non-empty list of ints >= 1"),
]


@pytest.mark.parametrize("override, named, allowed", BAD, ids=[b[0] for b in BAD])
def test_bad_setting_is_refused_before_the_first_env_step(
    tmp_path, monkeypatch, override, named, allowed
):
    overrides = [override]
    if override.startswith("init_from"):
        overrides.append("resume=some/checkpoint.pt")

    def no_env(*args, **kwargs):
        raise AssertionError("an env was built before the config was checked")

    monkeypatch.setattr(ppo_mod, "make_env", no_env)
    with pytest.raises(ValueError, match=named) as error:
        PPOTrainer(make_cfg(*overrides), tmp_path)
    assert re.search(allowed, str(error.value)), str(error.value)
    assert not (tmp_path / "checkpoints").exists()  # nothing was written either


@pytest.mark.parametrize(
    "override, key", [("+env.bogus=1", "bogus"), ("+model.bogus_width=3", "bogus_width")]
)
def test_unknown_env_and_model_keys_are_named(tmp_path, override, key):
    with pytest.raises(ValueError, match=rf"{key}.*allowed"):
        PPOTrainer(make_cfg(override), tmp_path)


def test_the_recipe_defaults_are_the_dataclass_defaults():
    """One home for defaults: configs/ppo_urma.yaml states TrainConfig's defaults."""
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        cfg = TrainConfig.from_cfg(compose("ppo_urma"))
    default = TrainConfig()
    for section in ("ppo", "checkpoint", "logging", "blowup"):
        assert getattr(cfg, section) == getattr(default, section), section
    for key in ("seed", "run_name", "num_envs", "steps_per_env", "total_frames", "max_minutes"):
        assert getattr(cfg, key) == getattr(default, key), key


@pytest.mark.parametrize("preset", sorted(p.stem for p in (CONFIGS / "preset").glob("*.yaml")))
def test_every_preset_composes_into_a_valid_train_config(preset):
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        cfg = TrainConfig.from_cfg(compose("ppo_urma", overrides=[f"preset={preset}"]))
    assert cfg.total_frames >= 1


def test_base_settle_is_base_drift_with_a_linear_decay():
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        drift = compose("ppo_urma", overrides=["preset=base_drift"])
        settle = compose("ppo_urma", overrides=["preset=base_settle"])
    assert settle.env == drift.env and settle.randomization == drift.randomization
    assert drift.ppo.lr_schedule == "adaptive" and settle.ppo.lr_schedule == "linear"
    assert settle.total_frames == 500 * settle.num_envs * settle.steps_per_env


def test_base_trim_is_base_settle_with_the_heading_terms_doubled():
    with initialize_config_dir(config_dir=str(CONFIGS), version_base="1.3"):
        settle = compose("ppo_urma", overrides=["preset=base_settle"])
        trim = compose("ppo_urma", overrides=["preset=base_trim"])
    s_scales, t_scales = settle.env.rewards.scales, trim.env.rewards.scales
    changed = {k for k in t_scales if t_scales[k] != s_scales.get(k)}
    assert changed == {"heading", "heading_drift"}
    for k in changed:
        assert t_scales[k] == 2 * s_scales[k]
    assert trim.randomization == settle.randomization and trim.ppo == settle.ppo
    assert trim.total_frames == 400 * trim.num_envs * trim.steps_per_env
