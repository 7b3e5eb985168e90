"""Inference checkpoints: the converted file acts exactly as the training checkpoint, keeps
no training state, cannot be resumed, and an adapter is re-pointed at its converted policy."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from embodyrl.inference import (
    ADAPTER_FORMAT,
    POLICY_FORMAT,
    checkpoint_digests,
    convert_checkpoint,
    is_inference,
)
from embodyrl.io import file_md5, file_sha256
from embodyrl.modules.loading import load_policy
from embodyrl.tasks.factory import make_env
from embodyrl.training.pipeline import hydra_compose
from embodyrl.training.ppo import PPOTrainer
from embodyrl.training.resume import check_resumable

SMOKE = ["preset=smoke", "logging.wandb_mode=disabled", "threads=1", "max_minutes=null"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A smoke PPO run's training checkpoint (3 iterations)."""
    run = tmp_path_factory.mktemp("run")
    PPOTrainer(hydra_compose("ppo_urma", SMOKE), run).train()
    return run / "checkpoints" / "latest.pt"


def actions(checkpoint, steps: int = 6) -> torch.Tensor:
    actor, state = load_policy(checkpoint)
    cfg = state["config"]
    env = make_env(4, 7, cfg["env"], cfg["randomization"])
    td, out = env.reset(), []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(steps):
            td = actor(td)
            out.append(td["action"].clone())
            td = env.step(td)["next"]
    return torch.stack(out)


def test_converted_policy_acts_exactly_as_the_training_checkpoint(trained, tmp_path):
    converted = convert_checkpoint(trained, tmp_path / "policy.pt")
    assert converted["format"] == POLICY_FORMAT and is_inference(
        load_checkpoint(tmp_path / "policy.pt")
    )
    assert torch.equal(actions(trained), actions(tmp_path / "policy.pt"))


def test_inference_checkpoint_keeps_weights_and_configs_only(trained, tmp_path):
    state = convert_checkpoint(trained, tmp_path / "policy.pt")
    assert not {"optimizer", "env", "carrier", "rng", "transforms", "schedule"} & set(state)
    assert {"actor", "critic", "config", "counters", "commits"} <= set(state)
    assert state["config"]["env"] == load_checkpoint(trained)["config"]["env"]
    assert state["converted_from"]["sha256"] == file_sha256(trained)
    assert (tmp_path / "policy.pt").stat().st_size < trained.stat().st_size / 2


def test_digests_of_a_conversion_name_its_training_checkpoint_too(trained, tmp_path):
    convert_checkpoint(trained, tmp_path / "policy.pt")
    for digest in (file_sha256, file_md5):
        assert checkpoint_digests(trained, digest) == {digest(trained)}
        assert checkpoint_digests(tmp_path / "policy.pt", digest) == {
            digest(tmp_path / "policy.pt"),
            digest(trained),
        }


def test_resume_of_an_inference_checkpoint_points_to_init_from(trained, tmp_path):
    path = tmp_path / "policy.pt"
    convert_checkpoint(trained, path)
    with pytest.raises(ValueError, match=f"init_from={path}"):
        check_resumable(path, load_checkpoint(path), needs=("optimizer", "env", "counters"))


def test_init_from_an_inference_checkpoint_trains_on(trained, tmp_path):
    path = tmp_path / "policy.pt"
    convert_checkpoint(trained, path)
    cfg = hydra_compose("ppo_urma", [*SMOKE, f"init_from={path}", "total_frames=64"])
    trainer = PPOTrainer(cfg, tmp_path / "next")
    before = {k: v.clone() for k, v in trainer.actor.state_dict().items()}
    assert all(torch.equal(before[k], v) for k, v in load_checkpoint(path)["actor"].items())
    trainer.train()
    assert trainer.counters["frames"] == 64
    after = trainer.actor.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)  # it trained on them


def test_adapter_is_repointed_at_the_policy_it_was_converted_with(trained, tmp_path):
    policy = tmp_path / "policy.pt"
    convert_checkpoint(trained, policy)
    adapter = {
        "adapter": {"w": torch.ones(2)},
        "adapter_config": {"representation": "explicit"},
        "optimizer": {"state": {}},
        "base_policy": {"path": str(trained), "sha256": file_sha256(trained)},
    }
    save_checkpoint(tmp_path / "best.pt", adapter)
    out = convert_checkpoint(tmp_path / "best.pt", tmp_path / "adapter.pt", base_policy=policy)
    assert out["format"] == ADAPTER_FORMAT and "optimizer" not in out
    assert out["base_policy"]["sha256"] == file_sha256(policy)
    assert out["base_policy"]["converted_from_sha256"] == file_sha256(trained)
    adapter["base_policy"]["sha256"] = "0" * 64  # trained on another policy: refused
    save_checkpoint(tmp_path / "other.pt", adapter)
    with pytest.raises(CheckpointError, match="not the same policy"):
        convert_checkpoint(tmp_path / "other.pt", tmp_path / "x.pt", base_policy=policy)


def test_a_file_that_is_no_model_is_refused_naming_its_entries(tmp_path):
    save_checkpoint(tmp_path / "x.pt", {"weights": torch.ones(1)})
    with pytest.raises(CheckpointError, match="weights"):
        convert_checkpoint(tmp_path / "x.pt", tmp_path / "y.pt")
