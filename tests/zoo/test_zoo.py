"""The shipped models: the registry's digests match the files, names load (policy, adapter,
the composed adaptive policy), a changed file is refused, and artifacts/ stays small."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl import zoo
from embodyrl.eval.adaptive_env import make_adaptive_env
from embodyrl.inference import is_inference
from embodyrl.io import file_sha256
from embodyrl.keys import ESTIMATE

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = {"nominal_policy", "base_policy", "adapter_explicit", "adapter_latent"}


def test_registry_names_the_four_shipped_models_with_their_digests():
    assert set(zoo.MODELS) == SHIPPED
    for name, entry in zoo.MODELS.items():
        path = ROOT / "artifacts" / entry.folder / entry.file
        assert file_sha256(path) == entry.sha256, name
        assert is_inference(torch.load(path, weights_only=True)), name


def test_every_shipped_folder_has_its_card_files():
    for name in SHIPPED:
        folder = ROOT / "artifacts" / name
        for f in (
            "MODEL_CARD.md",
            "eval.json",
            "lineage.json",
            "metrics.csv",
            "learning_curve.png",
        ):
            assert (folder / f).is_file(), f"{name}/{f}"


def test_load_policy_and_adapter_by_name():
    policy, state = zoo.load_policy("base_policy")
    assert not policy.training and "optimizer" not in state
    adapter, astate = zoo.load_adapter("adapter_explicit")
    assert astate["adapter_config"]["representation"] == "explicit"


@pytest.mark.parametrize("adapter", ["adapter_explicit", "adapter_latent"])
def test_shipped_adapters_compose_with_the_shipped_base_policy(adapter):
    actor, states = zoo.load_adaptive_policy("base_policy", adapter)
    assert states["adapter"]["base_policy"]["sha256"] == zoo.MODELS["base_policy"].sha256
    env = make_adaptive_env("base_policy", adapter, "fr_leg_0.1", num_envs=3, nthread=1).env
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(5, actor, break_when_any_done=False)
    assert td["action"].shape == (3, 5, 12) and torch.isfinite(td["action"]).all()
    estimate = td.get(ESTIMATE)  # the adapter's output, which the URMA core read
    assert torch.isfinite(estimate.get("body_description")).all()
    assert not torch.equal(td["action"][:, 0], td["action"][:, -1])  # the robot is acted on


def test_unknown_name_wrong_kind_and_changed_file_are_refused(tmp_path):
    with pytest.raises(KeyError, match="base_policy"):
        zoo.model_path("base_polcy")
    with pytest.raises(ValueError, match="is a adapter, not a policy"):
        zoo.load_policy("adapter_explicit")
    shutil.copytree(ROOT / "artifacts" / "base_policy", tmp_path / "base_policy")
    with open(tmp_path / "base_policy" / "policy.pt", "ab") as f:
        f.write(b"\0")
    with pytest.raises(ValueError, match="sha256"):
        zoo.load_policy("base_policy", root=tmp_path)


def test_root_comes_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(zoo.ENV_VAR, str(tmp_path))
    assert zoo.artifacts_root() == tmp_path
    with pytest.raises(FileNotFoundError, match="not found"):
        zoo.model_path("base_policy")


def tracked_artifacts() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "artifacts"], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.split()  # fmt: skip
    return [ROOT / p for p in out if (ROOT / p).is_file()]


def test_artifacts_stay_within_budget():
    files = tracked_artifacts()
    if not files:
        pytest.skip("not a git checkout")
    assert sum(p.stat().st_size for p in files) <= 25 * 2**20
    folders = {p.relative_to(ROOT / "artifacts").parts[0] for p in files}
    assert folders <= SHIPPED | {"paper_eval", "benchmarks"}  # models, results, speed records
    assert all(p.stat().st_size <= 1_000_000 for p in files if p.suffix == ".gif")


def test_a_name_that_is_neither_a_model_nor_a_file_names_the_zoo():
    with pytest.raises(FileNotFoundError) as e:
        zoo.resolve("base_polcy", kind="policy", key="checkpoint")
    assert str(e.value).startswith("checkpoint='base_polcy' is neither a shipped policy [")
    assert "'base_policy'" in str(e.value) and "adapter_explicit" not in str(e.value)
    assert zoo.resolve(__file__) == Path(__file__)  # an existing file is taken as it is
