"""Adapter SL training (embodyrl.training.adapter_sl) on the recipe's smoke preset: logs and
checkpoints, resume, early stopping, errors for a dataset or settings that do not fit."""

import csv

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from embodyrl.checkpoint import save_checkpoint
from embodyrl.envs.description import KP_SCALE
from embodyrl.io import file_sha256
from embodyrl.modules.adapters import load_adapter
from embodyrl.robots.go2 import constants as go2
from embodyrl.training.adapter_sl import AdapterTrainConfig, train_adapter
from tests.data.conftest import POLICY, ROOT


@pytest.fixture(autouse=True)
def _one_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def cfg(dataset, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        c = compose("adapter_sl", ["adapter_sl=smoke", f"dataset={dataset}", *overrides])
    plain = OmegaConf.to_container(c, resolve=True)
    plain.pop("hydra", None)
    return plain


def rows(run_dir):
    with (run_dir / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("representation", ["explicit", "latent"])
def test_smoke_run_logs_group_rmse_and_keeps_a_loadable_best_checkpoint(
    tiny_dataset, tmp_path, representation
):
    result = train_adapter(cfg(tiny_dataset, f"adapter.representation={representation}"), tmp_path)
    assert result["stopped"] == "max_steps"
    logged = rows(tmp_path)
    assert [int(r["step"]) for r in logged] == [10, 20, 30]
    groups = ["nominal", "torque_limit", "range_min", "range_max"]
    groups = groups if representation == "explicit" else ["joint_latent"]
    for group in [*groups, "trunk_mass"]:
        assert float(logged[-1][f"val/rmse_{group}_norm"]) > 0
    adapter, state = load_adapter(tmp_path / "best.pt")  # weights_only=True
    assert adapter.module.cfg.representation == representation
    assert state["base_policy"]["sha256"] == file_sha256(POLICY)
    assert state["step"] == result["step"]


def test_the_gains_preset_learns_the_pd_gains_as_two_more_groups(tiny_dataset, tmp_path):
    train_adapter(cfg(tiny_dataset, "+adapter_sl@_global_=gains"), tmp_path)
    adapter, _ = load_adapter(tmp_path / "best.pt")
    assert adapter.module.cfg.columns == (
        "nominal", "torque_limit", "kp", "kd", "range_min", "range_max"
    )  # fmt: skip
    logged = rows(tmp_path)[-1]
    for group in ("kp", "kd", "range_min", "trunk_mass"):
        assert float(logged[f"val/rmse_{group}_norm"]) > 0
    # the normalisers are the dataset's own gains: the Go2's Kp / KP_SCALE on average
    kp = adapter.module.joint_mean[:, 2] * KP_SCALE
    assert torch.all((kp > 0.5 * go2.KP) & (kp < 1.5 * go2.KP))


def test_resume_continues_from_the_latest_checkpoint(tiny_dataset, tmp_path):
    train_adapter(cfg(tiny_dataset, "train.max_steps=20"), tmp_path)
    first = torch.load(tmp_path / "latest.pt", weights_only=True)
    assert first["step"] == 20
    assert first["stopped"] == "max_steps" and first["wall_clock_s"] > 0
    result = train_adapter(cfg(tiny_dataset, "train.max_steps=30"), tmp_path)
    assert [int(r["step"]) for r in rows(tmp_path)] == [10, 20, 30]
    second = torch.load(tmp_path / "latest.pt", weights_only=True)
    assert second["step"] == 30
    assert result["stopped"] == "max_steps"
    assert second["wall_clock_s"] > first["wall_clock_s"]  # the sessions' times add up


def test_early_stopping_when_validation_stops_improving(tiny_dataset, tmp_path):
    result = train_adapter(
        cfg(tiny_dataset, "train.lr=0.0", "train.patience=1", "train.max_steps=1000"), tmp_path
    )
    assert result["stopped"] == "early_stopping"
    latest = torch.load(tmp_path / "latest.pt", weights_only=True)
    assert latest["step"] == 20 and latest["stopped"] == "early_stopping"


def test_init_from_starts_a_new_run_from_a_trained_adapter(tiny_dataset, tmp_path):
    first = train_adapter(cfg(tiny_dataset, "train.max_steps=30"), tmp_path / "first")
    trained = torch.load(tmp_path / "first" / "best.pt", weights_only=True)
    second = train_adapter(
        cfg(
            tiny_dataset,
            f"init_from={tmp_path / 'first' / 'best.pt'}",
            "train.lr=0.0",  # no updates: the new run validates exactly the loaded weights
            "train.max_steps=10",
            "adapter.embed_dim=8",  # ignored: the architecture is the checkpoint's
        ),
        tmp_path / "second",
    )
    assert second["step"] == 10  # a new run: its own step count
    assert second["val/rmse_all_norm"] == pytest.approx(first["val/rmse_all_norm"], rel=1e-5)
    state = torch.load(tmp_path / "second" / "best.pt", weights_only=True)
    assert state["adapter_config"] == trained["adapter_config"]
    for name, value in trained["adapter"].items():
        torch.testing.assert_close(state["adapter"][name], value, rtol=0, atol=0)


def test_init_from_a_missing_or_foreign_adapter_is_refused(tiny_dataset, tmp_path):
    with pytest.raises(FileNotFoundError, match="init_from=.*nowhere.pt: no such adapter"):
        train_adapter(cfg(tiny_dataset, f"init_from={tmp_path / 'nowhere.pt'}"), tmp_path / "a")
    train_adapter(cfg(tiny_dataset, "train.max_steps=10"), tmp_path / "b")
    state = torch.load(tmp_path / "b" / "best.pt", weights_only=True)
    state["base_policy"] = {**state["base_policy"], "sha256": "0" * 64}
    foreign = tmp_path / "foreign.pt"
    save_checkpoint(foreign, state)
    with pytest.raises(ValueError, match="trained for base policy sha256 000000000000"):
        train_adapter(cfg(tiny_dataset, f"init_from={foreign}"), tmp_path / "c")


def test_dataset_mismatches_are_named(tiny_dataset, tmp_path):
    other = tmp_path / "other_policy.pt"
    save_checkpoint(other, {"actor": {}, "config": {}})
    with pytest.raises(ValueError, match="is not the policy dataset .* was collected with"):
        train_adapter(cfg(tiny_dataset, f"base_policy={other}"), tmp_path / "a")
    with pytest.raises(ValueError, match="adapter.latent_dim=5 but dataset .* 32-dim latents"):
        train_adapter(
            cfg(tiny_dataset, "adapter.representation=latent", "+adapter.latent_dim=5"),
            tmp_path / "b",
        )
    with pytest.raises(FileNotFoundError, match="does not exist"):
        train_adapter(cfg(tmp_path / "nowhere"), tmp_path / "c")


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("batch_size", 0, r"train.batch_size must be an integer >= 1, got 0"),
        ("eval_every", 2.5, r"train.eval_every must be an integer >= 1, got 2.5"),
        ("max_minutes", 0, r"train.max_minutes must be > 0 or null, got 0"),
        ("lr", -1.0, r"train.lr must be >= 0, got -1.0"),
    ],
)
def test_bad_train_settings_are_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        AdapterTrainConfig(**{field: value})


def test_unknown_train_key_is_refused_before_any_work(tiny_dataset, tmp_path):
    with pytest.raises(ValueError, match=r"unknown config keys \['max_step'\] in train"):
        train_adapter(cfg(tiny_dataset, "+train.max_step=5"), tmp_path)
    assert not (tmp_path / "metrics.csv").exists()


def test_validation_rmse_is_read_against_the_mean_predictor_and_the_shipped_adapter():
    from embodyrl.training.adapter_sl import rmse_context, shipped_rmse

    shipped = shipped_rmse()
    assert shipped is not None and 0.0 < shipped < 1.0  # the shipped explicit adapter beats it
    better = rmse_context(0.62)
    assert better.startswith("val/rmse_all_norm 0.620: 1.0 is the mean predictor")
    assert "better than it" in better and "no better" not in better
    assert f"the shipped adapter_explicit reached {shipped:.3f}" in better
    assert "no better than it" in rmse_context(1.013)
    assert rmse_context(None) is None
