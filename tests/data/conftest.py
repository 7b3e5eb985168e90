"""A tiny dataset collected once per session with the committed base policy."""

from pathlib import Path

import pytest

from embodyrl.data import CollectConfig, Collection

ROOT = Path(__file__).resolve().parents[2]
POLICY = str(ROOT / "artifacts/base_policy/policy.pt")


def tiny_config(out_dir, **overrides) -> CollectConfig:
    """10 trajectories x 24 steps in chunks of 5 envs, one thread."""
    values = {"out_dir": str(out_dir), "base_policy": POLICY, "trajectories": 10, "steps": 24,
              "num_envs": 5, "batch_steps": 8, "threads": 1}  # fmt: skip
    return CollectConfig(**{**values, **overrides})


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("data") / "tiny"
    Collection(tiny_config(root, env={"episode_length": 10})).run()
    return root
