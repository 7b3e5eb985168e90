"""The adaptive policy compiled ahead of time (AOTInductor) gives the eager module's mean
action within 1e-5 at any batch size, keeps its package where asked, and is refused without
a C++ compiler before any work."""

from __future__ import annotations

import pytest
import torch

from embodyrl import zoo
from embodyrl.modules import compiled
from embodyrl.modules.compiled import compile_mean_action
from embodyrl.modules.export import MeanAction, example_inputs


@pytest.fixture(scope="module")
def adaptive():
    actor, _ = zoo.load_adaptive_policy("base_policy", "adapter_explicit")
    return actor.eval()


def test_the_compiled_policy_equals_the_eager_one_and_keeps_its_package(adaptive, tmp_path):
    package = tmp_path / "deploy" / "adaptive.pt2"
    fast = compile_mean_action(adaptive, package_path=package)
    eager = MeanAction(adaptive)
    with torch.no_grad():
        for batch, seed in ((1, 5), (4, 6), (33, 7)):  # the batch size stays dynamic
            x = example_inputs(adaptive, batch, seed)
            out = fast(*x)
            assert out.shape == (batch, 12)
            torch.testing.assert_close(out, eager(*x), atol=1e-5, rtol=0)
    assert package.is_file() and package.stat().st_size > 0


def test_without_a_compiler_it_says_so_before_exporting(adaptive, monkeypatch):
    monkeypatch.setattr(compiled.shutil, "which", lambda name: None)
    monkeypatch.setattr(
        compiled, "export_mean_action", lambda policy: pytest.fail("exported anyway")
    )
    with pytest.raises(RuntimeError, match=r"needs a C\+\+ compiler"):
        compile_mean_action(adaptive)
