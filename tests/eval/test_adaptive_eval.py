"""Closed-loop evaluation with an adapter: the adaptive row runs on the same trials as the
Oracle and No Adaptation rows (which stay exactly as without it), its estimate errors are the
truth's, and an adapter that does not fit the policy is refused by name."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from embodyrl.adaptation import FEATURE_NAMES
from embodyrl.checkpoint import save_checkpoint
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.envs import Go2EnvConfig
from embodyrl.envs.description import ADAPTABLE_COLUMNS, MASS_SCALE, column_indices
from embodyrl.eval.conditions import evaluate_conditions
from embodyrl.eval.estimates import (
    EstimateProbe,
    estimate_metrics,
    load_adaptive_probe,
    summarize_estimates,
)
from embodyrl.keys import (
    BODY_DESCRIPTION,
    EST_BODY_DESCRIPTION,
    EST_JOINT_PARAMS,
    JOINT_DESCRIPTION,
)
from embodyrl.modules import AdapterConfig, adapter_state, load_policy, make_adapter

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "artifacts" / "nominal_policy" / "policy.pt"
TINY = AdapterConfig(window=4, embed_dim=8, joint_layers=1, heads=2, head_hidden=8)


def tiny_adapter(path: Path, **feature_overrides) -> Path:
    torch.manual_seed(0)
    env = dataclass_from_dict(Go2EnvConfig, load_policy(POLICY)[1]["config"].get("env"), "env")
    features = {
        "names": list(FEATURE_NAMES),
        "action_scale": env.action_scale,
        "joint_pos_scale": env.obs_scales.joint_pos,
        **feature_overrides,
    }
    save_checkpoint(path, {**adapter_state(make_adapter(TINY)), "features": features})
    return path


def test_estimate_errors_are_measured_against_the_truth_before_the_failure():
    n, t, j = 2, 3, 12
    truth = torch.rand(n, t, j, 13)
    columns = list(ADAPTABLE_COLUMNS.values())
    estimate = truth[..., columns].clone()
    estimate[..., 2] += 0.1  # range_min off by 0.1 in every joint
    body = torch.zeros(n, t, 1)
    td = TensorDict(
        {
            JOINT_DESCRIPTION: truth,
            BODY_DESCRIPTION: body,
            EST_BODY_DESCRIPTION: body + torch.tensor([0.2, -0.4]).view(n, 1, 1),
            EST_JOINT_PARAMS: estimate,
        },
        batch_size=[n, t],
    )
    EstimateProbe(explicit=True)(td)
    per_trial = estimate_metrics(td, fail_step=torch.tensor([3, 1]))  # trial 1 fails at step 1
    assert per_trial["est_steps"].tolist() == [3.0, 1.0]
    s = summarize_estimates(per_trial)
    assert s["estimate_rmse_range_min"] == pytest.approx(0.1, rel=1e-5)
    assert s["estimate_rmse_nominal"] == pytest.approx(0.0, abs=1e-6)
    assert s["estimate_rmse"] == pytest.approx(0.1 / 2, rel=1e-5)  # one column of four
    kg = [0.2 * MASS_SCALE] * 3 + [-0.4 * MASS_SCALE]  # 3 steps of trial 0, 1 of trial 1
    assert s["trunk_mass_abs_error_kg"] == pytest.approx(sum(map(abs, kg)) / 4, rel=1e-5)
    assert s["trunk_mass_bias_kg"] == pytest.approx(sum(kg) / 4, rel=1e-5)


def test_a_gains_adapter_is_measured_on_its_own_columns():
    n, t, j = 2, 3, 12
    truth = torch.rand(n, t, j, 13)
    columns = ("nominal", "torque_limit", "kp", "kd", "range_min", "range_max")
    estimate = truth[..., column_indices(columns)].clone()
    estimate[..., columns.index("kd")] += 0.2  # Kd off by 0.2 in every joint
    body = torch.zeros(n, t, 1)
    td = TensorDict(
        {
            JOINT_DESCRIPTION: truth,
            BODY_DESCRIPTION: body,
            EST_BODY_DESCRIPTION: body,
            EST_JOINT_PARAMS: estimate,
        },
        batch_size=[n, t],
    )
    EstimateProbe(explicit=True, columns=columns)(td)
    s = summarize_estimates(estimate_metrics(td, torch.tensor([3, 3]), columns))
    assert s["estimate_rmse_kd"] == pytest.approx(0.2, rel=1e-5)
    assert s["estimate_rmse_kp"] == pytest.approx(0.0, abs=1e-6)
    assert s["estimate_rmse"] == pytest.approx(0.0, abs=1e-6)  # the paper's four: exact


def test_a_mismatched_adapter_is_refused_by_name(tmp_path):
    env_cfg = load_policy(POLICY)[1]["config"].get("env")
    scaled = tiny_adapter(tmp_path / "scaled.pt", action_scale=0.5)
    with pytest.raises(ValueError, match=r"trained on features scaled with .*'action_scale': 0.5"):
        load_adaptive_probe(POLICY, scaled, env_cfg)
    other = tiny_adapter(tmp_path / "other.pt", names=["joint_pos"] * 8)
    with pytest.raises(ValueError, match=r"trained on features \['joint_pos'"):
        load_adaptive_probe(POLICY, other, env_cfg)
    with pytest.raises(ValueError, match=r"'adaptive' needs an adaptive policy .*adapter="):
        evaluate_conditions(load_policy(POLICY)[0], ["fr_leg_0.3"], descriptions=["adaptive"])
    with pytest.raises(ValueError, match=r"descriptions=\[\]: nothing to evaluate.*adapter="):
        evaluate_conditions(load_policy(POLICY)[0], ["fr_leg_0.3"], descriptions=[])


def test_evaluate_with_an_adapter_end_to_end(tmp_path):
    adapter = tiny_adapter(tmp_path / "adapter.pt")
    cmd = [
        sys.executable,
        "recipes/evaluate_locomotion.py",
        f"checkpoint={POLICY}",
        f"adapter={adapter}",
        "trials=2",
        "num_steps=20",
        "eval_conditions=[fr_leg_0.3]",
        f"hydra.run.dir={tmp_path / 'run'}",
    ]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Adaptive" in out.stdout and "trunk mass abs. error" in out.stdout
    evaluation = json.loads((tmp_path / "run" / "eval.json").read_text())
    rows = evaluation["results"]["fr_leg_0.3"]
    assert set(rows) == {"true", "nominal", "adaptive"}
    adaptive = rows["adaptive"]
    assert adaptive["trials"] == 2 and adaptive["episode_s"] == rows["true"]["episode_s"]
    # the pooled RMSE is the root of the mean of the four columns' squares, and a mean
    # |error| lies between the |mean error| and the RMSE (an untrained adapter errs: > 0)
    per_column = [adaptive[f"estimate_rmse_{c}"] ** 2 for c in ADAPTABLE_COLUMNS]
    assert adaptive["estimate_rmse"] == pytest.approx((sum(per_column) / len(per_column)) ** 0.5)
    mass = [adaptive[f"trunk_mass_{k}"] for k in ("bias_kg", "abs_error_kg", "rmse_kg")]
    assert 0 < abs(mass[0]) <= mass[1] * (1 + 1e-6) and mass[1] <= mass[2] * (1 + 1e-6)
    assert set(ADAPTABLE_COLUMNS) == {
        k.removeprefix("estimate_rmse_") for k in adaptive if k.startswith("estimate_rmse_")
    }
    assert evaluation["protocol"]["adapter"]["config"]["window"] == TINY.window
    # the Oracle and No Adaptation rows are exactly those of an evaluation without an adapter
    policy, state = load_policy(POLICY)
    before = evaluate_conditions(
        policy,
        ["fr_leg_0.3"],
        trials=2,
        seed=123,
        env_cfg=state["config"].get("env"),
        num_steps=20,
        descriptions=[True, "nominal"],
    )["fr_leg_0.3"]
    assert {k: rows[k] for k in ("true", "nominal")} == before
    # descriptions=[]: the adaptive row only, exactly the one measured next to the others
    only = [*cmd[:-1], "descriptions=[]", f"hydra.run.dir={tmp_path / 'only'}"]
    out = subprocess.run(only, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    alone = json.loads((tmp_path / "only" / "eval.json").read_text())
    assert alone["results"] == {"fr_leg_0.3": {"adaptive": adaptive}}
    assert alone["protocol"]["descriptions"] == ["adaptive"]
