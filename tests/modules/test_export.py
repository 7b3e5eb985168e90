"""The adaptive policy (history -> adapter -> URMA) exported with torch.export: reloaded from
its .pt2 file, it gives the eager module's mean action within 1e-5 at any batch size, and a
call with the wrong inputs is refused."""

from __future__ import annotations

import json

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl import zoo
from embodyrl.keys import HISTORY, HISTORY_MASK
from embodyrl.modules.export import MeanAction, example_inputs, load_exported, write_export
from recipes.export_program import main as export_recipe


@pytest.fixture(scope="module")
def adaptive():
    actor, _ = zoo.load_adaptive_policy("base_policy", "adapter_explicit")
    return actor.eval()


def test_mean_action_is_the_actors_deterministic_action(adaptive):
    """Against the whole ProbabilisticActor run as a user runs it, not the module it wraps."""
    x = example_inputs(adaptive, 3)
    td = TensorDict(dict(zip(adaptive.in_keys, x, strict=True)), batch_size=[3])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        action = adaptive(td).get("action")
        mean = MeanAction(adaptive)(*x)
    assert mean.shape == (3, 12)
    torch.testing.assert_close(mean, action, atol=1e-5, rtol=0)
    assert adaptive.in_keys[:2] == [HISTORY, HISTORY_MASK]


def test_the_reloaded_program_equals_the_eager_policy(adaptive, tmp_path):
    info = write_export(adaptive, tmp_path / "adaptive.pt2")
    program = load_exported(tmp_path / "adaptive.pt2")
    eager = MeanAction(adaptive)
    with torch.no_grad():
        for batch, seed in ((1, 5), (4, 6), (33, 7)):  # the batch size is dynamic
            x = example_inputs(adaptive, batch, seed)
            torch.testing.assert_close(program(*x), eager(*x), atol=1e-5, rtol=0)
    assert info["max_abs_diff"] <= 1e-5
    assert [i["key"] for i in info["inputs"]] == [
        "history",
        "history_mask",
        "joint_state",
        "body_state",
    ]
    assert info["inputs"][0]["shape"] == ["B", 12, 20, 8]


def test_a_call_with_missing_inputs_is_refused(adaptive):
    x = example_inputs(adaptive, 1)
    with pytest.raises(ValueError, match="expected 4 inputs"):
        MeanAction(adaptive)(*x[:3])


def test_the_recipe_exports_the_oracle_policy_by_name(tmp_path):
    info = export_recipe(["base_policy", "none", str(tmp_path), "--compile"])
    assert (tmp_path / "oracle_policy.pt2").is_file()
    assert info["compiled"] == str(tmp_path / "oracle_policy_aoti.pt2")
    assert (tmp_path / "oracle_policy_aoti.pt2").stat().st_size > 0
    assert json.loads((tmp_path / "oracle_policy.json").read_text())["sources"]["policy"]["sha256"]
    assert info["max_abs_diff"] <= 1e-5
    assert info["inputs"][0]["key"] == ["embodiment", "joint_description"]


@pytest.mark.parametrize(
    "args, start, named",
    [
        (["base_polic", "none"], "error: policy='base_polic' is neither a shipped policy [",
         "'base_policy'"),
        (["base_policy", "adapter_explict"],
         "error: adapter='adapter_explict' is neither a shipped adapter [", "'adapter_explicit'"),
    ],
)  # fmt: skip
def test_the_recipe_ends_a_typod_model_name_on_one_error_line(tmp_path, args, start, named):
    with pytest.raises(SystemExit) as e:
        export_recipe([*args, str(tmp_path)])
    assert str(e.value).startswith(start) and str(e.value).endswith("] nor a file")
    assert named in str(e.value) and "\n" not in str(e.value)
    assert list(tmp_path.iterdir()) == []
