"""The adapter SL recipe on the smoke preset: logs and checkpoints, resume, early stopping,
errors for a dataset that does not fit the run."""

import csv
import importlib.util

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from embodyrl.checkpoint import save_checkpoint
from embodyrl.io import file_sha256
from embodyrl.modules.adapters import load_adapter
from tests.data.conftest import POLICY, ROOT

_spec = importlib.util.spec_from_file_location("adapter_sl", ROOT / "recipes/adapter_sl.py")
recipe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(recipe)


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
    result = recipe.train_adapter(
        cfg(tiny_dataset, f"adapter.representation={representation}"), tmp_path
    )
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


def test_resume_continues_from_the_latest_checkpoint(tiny_dataset, tmp_path):
    recipe.train_adapter(cfg(tiny_dataset, "train.max_steps=20"), tmp_path)
    first = torch.load(tmp_path / "latest.pt", weights_only=True)
    assert first["step"] == 20
    result = recipe.train_adapter(cfg(tiny_dataset, "train.max_steps=30"), tmp_path)
    assert [int(r["step"]) for r in rows(tmp_path)] == [10, 20, 30]
    assert torch.load(tmp_path / "latest.pt", weights_only=True)["step"] == 30
    assert result["stopped"] == "max_steps"


def test_early_stopping_when_validation_stops_improving(tiny_dataset, tmp_path):
    result = recipe.train_adapter(
        cfg(tiny_dataset, "train.lr=0.0", "train.patience=1", "train.max_steps=1000"), tmp_path
    )
    assert result["stopped"] == "early_stopping"
    assert torch.load(tmp_path / "latest.pt", weights_only=True)["step"] == 20


def test_dataset_mismatches_are_named(tiny_dataset, tmp_path):
    other = tmp_path / "other_policy.pt"
    save_checkpoint(other, {"actor": {}, "config": {}})
    with pytest.raises(ValueError, match="is not the policy dataset .* was collected with"):
        recipe.train_adapter(cfg(tiny_dataset, f"base_policy={other}"), tmp_path / "a")
    with pytest.raises(ValueError, match="adapter.latent_dim=5 but dataset .* 32-dim latents"):
        recipe.train_adapter(
            cfg(tiny_dataset, "adapter.representation=latent", "+adapter.latent_dim=5"),
            tmp_path / "b",
        )
    with pytest.raises(FileNotFoundError, match="does not exist"):
        recipe.train_adapter(cfg(tmp_path / "nowhere"), tmp_path / "c")
