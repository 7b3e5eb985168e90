"""Evaluation runs torch on one thread beside the simulator's threads and gives the caller's
thread count back afterwards, also when the evaluation fails."""

from __future__ import annotations

import pytest
import torch
from tensordict.nn import TensorDictModule

from embodyrl.eval.conditions import evaluate_conditions
from embodyrl.eval.threads import EVAL_TORCH_THREADS, torch_threads


def recording_policy(seen: list[int]) -> TensorDictModule:
    def act(joint_state):
        seen.append(torch.get_num_threads())
        return torch.zeros(*joint_state.shape[:-2], 12)

    return TensorDictModule(act, in_keys=["joint_state"], out_keys=["action"])


@pytest.fixture
def two_threads():
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(before)


def test_the_evaluation_calls_the_policy_on_one_torch_thread(two_threads):
    seen: list[int] = []
    evaluate_conditions(
        recording_policy(seen), ["nominal_forward"], trials=2, num_steps=3, band=None
    )
    assert seen and set(seen) == {EVAL_TORCH_THREADS} == {1}
    assert torch.get_num_threads() == 2  # the caller's setting is back


def test_the_setting_is_restored_after_an_error_and_checked(two_threads):
    with pytest.raises(RuntimeError), torch_threads(1):
        assert torch.get_num_threads() == 1
        raise RuntimeError("boom")
    assert torch.get_num_threads() == 2
    with torch_threads(None):
        assert torch.get_num_threads() == 2
    with pytest.raises(ValueError, match="torch_threads=0"), torch_threads(0):
        pass
