"""The shipped nominal policy must act as it did on a fixed observation batch recorded before
the layering refactor (tests/fixtures/policy_actions.pt), to float32 rounding."""

from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl.modules.loading import load_policy

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = torch.load(ROOT / "tests/fixtures/policy_actions.pt", weights_only=True)


# fixture entry -> the shipped folder holding those weights now (converted to an inference
# checkpoint, same weights). The fixture's other entry, the v1 embodiment policy, is no longer
# shipped (it left the tree with the other superseded artifacts, commit 1d7f65d has it).
FOLDERS = {"ppo_urma_nominal": "nominal_policy"}


@pytest.mark.parametrize("name", sorted(FOLDERS))
def test_committed_policy_actions_match_the_recorded_ones_to_float32_rounding(name):
    policy, _ = load_policy(ROOT / "artifacts" / FOLDERS[name] / "policy.pt")
    obs = TensorDict(FIXTURE["observations"], batch_size=[48])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        out = policy(obs)
    for key in ("loc", "scale", "action"):
        # float32 rounding only: a different reduction order (thread count, index_select in
        # UniqueRows) moves the last bits; any real change of weights or wiring is far above
        torch.testing.assert_close(out[key], FIXTURE[name][key], atol=1e-6, rtol=1e-5)
