"""The committed policies must act bit-identically on a fixed observation batch recorded
before the layering refactor (tests/fixtures/policy_actions.pt)."""

from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl.modules.loading import load_policy

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = torch.load(ROOT / "tests/fixtures/policy_actions.pt", weights_only=True)


# fixture entry -> the artifact folder holding those weights now (the v1 embodiment policy moved
# to ppo_urma_embodiment_v1 when the issue-11 base policy took its place)
FOLDERS = {"ppo_urma_nominal": "ppo_urma_nominal", "ppo_urma_embodiment": "ppo_urma_embodiment_v1"}


@pytest.mark.parametrize("name", sorted(FOLDERS))
def test_committed_policy_actions_are_bit_identical(name):
    policy, _ = load_policy(ROOT / "artifacts" / FOLDERS[name] / "policy.pt")
    obs = TensorDict(FIXTURE["observations"], batch_size=[48])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        out = policy(obs)
    for key in ("loc", "scale", "action"):
        assert torch.equal(out[key], FIXTURE[name][key]), f"{name}: {key} changed"
