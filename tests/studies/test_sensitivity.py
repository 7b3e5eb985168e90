"""Description sensitivity (experiments/description_sensitivity) on a tiny URMA policy: exact
zeros for a zero-size perturbation, perturbed descriptions that change only what they should,
the JSON through its markdown renderer, argument errors, and the recipe end to end."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from embodyrl import keys
from embodyrl.checkpoint import save_checkpoint
from embodyrl.embodiment.terms import JOINTS_PER_LEG, LEG_NAMES
from embodyrl.envs.description import JOINT_COLUMNS, MASS_SCALE
from embodyrl.modules import URMAConfig, make_urma_actor
from experiments.description_sensitivity.probe import (
    DESCRIPTION_PERTURBATIONS,
    PERMUTATION_ROW,
    SENSOR_NOISE_ROW,
    checkpoint_sensitivity,
    collect_states,
    description_sensitivity,
    perturbed_descriptions,
)
from experiments.description_sensitivity.report import sensitivity_lines

ROOT = Path(__file__).resolve().parents[2]
SMALL = URMAConfig(
    latent_dim=16, mask_dim=8, core_sizes=(32, 16), decoder_hidden=16, critic_sizes=(32, 16)
)
RANGE_COLS = [JOINT_COLUMNS.index("range_min"), JOINT_COLUMNS.index("range_max")]


@pytest.fixture(scope="module")
def policy():
    torch.manual_seed(0)
    return make_urma_actor(SMALL).eval()


@pytest.fixture(scope="module")
def states(policy):
    return collect_states(policy, None, num_envs=3, steps=6, every=3, seed=1)


@pytest.fixture(scope="module")
def result(policy, states):
    return description_sensitivity(policy, states, seed=2)


def test_states_are_the_policy_inputs_every_few_steps(states):
    assert states.batch_size == torch.Size([6])  # 3 envs x (6 // 3) kept steps
    assert states.get(keys.JOINT_DESCRIPTION).shape == (6, 12, 13)
    assert states.get(keys.JOINT_STATE).abs().sum() > 0  # the robots moved


def test_zero_size_perturbation_gives_exactly_zero(policy, states):
    zero = {
        "FL range x1.0": ("FL", {"joint_limit_scale": {"FL": 1.0}}),
        "trunk mass +0 kg": (None, {"trunk_mass_offset": 0.0}),
        "Kp x1": (None, {"kp_scale": 1.0}),
    }
    out = description_sensitivity(policy, states, perturbations=zero)
    for name in zero:
        assert out["rows"][name] == dict.fromkeys(LEG_NAMES, 0.0), name
    assert out["summary"]["FL range x1.0"]["other_legs_over_sensor_noise"] == 0.0
    # the state references are not zero: a real noise and a real other state
    assert min(out["rows"][SENSOR_NOISE_ROW].values()) > 0
    assert min(out["rows"][PERMUTATION_ROW].values()) > 0


@pytest.mark.parametrize("leg", LEG_NAMES)
def test_locked_leg_changes_only_its_own_joint_range_rows(leg):
    descs = perturbed_descriptions({"locked": {"joint_limit_scale": {leg: 0.0}}})
    (nominal_j, nominal_b), (joint, body) = descs[""], descs["locked"]
    changed = (joint != nominal_j).any(dim=-1).nonzero().flatten().tolist()
    first = LEG_NAMES.index(leg) * JOINTS_PER_LEG
    assert changed == list(range(first, first + JOINTS_PER_LEG))
    cols = (joint != nominal_j).any(dim=0).nonzero().flatten().tolist()
    assert cols == RANGE_COLS
    # locked about the nominal position: min == max == nominal, in the same /pi units
    nominal_col = JOINT_COLUMNS.index("nominal")
    rows = joint[first : first + JOINTS_PER_LEG]
    torch.testing.assert_close(rows[:, RANGE_COLS[0]], rows[:, nominal_col])
    torch.testing.assert_close(rows[:, RANGE_COLS[1]], rows[:, nominal_col])
    assert torch.equal(body, nominal_b)


def test_payload_changes_only_the_body_description():
    descs = perturbed_descriptions({"+5": {"trunk_mass_offset": 5.0}})
    assert torch.equal(descs["+5"][0], descs[""][0])
    assert descs["+5"][1].item() - descs[""][1].item() == pytest.approx(5.0 / MASS_SCALE)


def test_every_row_and_summary(result):
    rows = result["rows"]
    assert list(rows) == [*DESCRIPTION_PERTURBATIONS, SENSOR_NOISE_ROW, PERMUTATION_ROW]
    assert all(set(v) == set(LEG_NAMES) for v in rows.values())
    s = result["summary"]["RL range x0.0"]
    assert s["own_leg"] == rows["RL range x0.0"]["RL"]
    others = [rows["RL range x0.0"][g] for g in ("FL", "FR", "RR")]
    assert s["other_legs"] == pytest.approx(sum(others) / 3)
    noise = sum(rows[SENSOR_NOISE_ROW][g] for g in ("FL", "FR", "RR")) / 3
    assert s["other_legs_over_sensor_noise"] == pytest.approx(s["other_legs"] / noise)
    assert set(result["summary"]) == {k for k, (leg, _) in DESCRIPTION_PERTURBATIONS.items() if leg}


def test_json_round_trips_through_sensitivity_lines(result):
    data = json.loads(json.dumps({"protocol": {"checkpoint": "x.pt", "states": 6}, **result}))
    lines = sensitivity_lines(data)
    table = [line for line in lines if line.startswith("| ") and "perturbation" not in line]
    assert len(table) == len(result["rows"])
    fr = next(line for line in table if line.startswith("| FR range x0.3 |"))
    cells = [c.strip() for c in fr.strip("|").split("|")][1:]
    assert [c.startswith("**") for c in cells] == [False, True, False, False]
    assert cells[1] == f"**{result['rows']['FR range x0.3']['FR']:.3f}**"
    assert not any("**" in line for line in table if "trunk mass" in line)
    assert any(line.startswith("- RR range x0.0: own leg") for line in lines)


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [({"num_envs": 0}, "num_envs"), ({"every": 0}, "every"), ({"every": 9}, "every=9")],
)
def test_collect_states_rejects_bad_counts(policy, kwargs, named):
    args = {"num_envs": 2, "steps": 4, "every": 2, "seed": 0, **kwargs}
    with pytest.raises(ValueError, match=named):
        collect_states(policy, None, **args)


def test_checkpoint_errors_name_the_value(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        checkpoint_sensitivity(tmp_path / "nope.pt", 4)
    (tmp_path / "some.pt").write_bytes(b"")
    with pytest.raises(ValueError, match="states must be an integer >= 1, got 0"):
        checkpoint_sensitivity(tmp_path / "some.pt", 0)


def test_recipe_writes_json_and_prints_the_table(tmp_path, policy):
    ckpt = tmp_path / "policy.pt"
    model = dataclasses.asdict(SMALL)
    save_checkpoint(ckpt, {"actor": policy.state_dict(), "config": {"model": model, "env": {}}})
    overrides = {
        "checkpoint": ckpt,
        "out_dir": tmp_path / "out",
        "hydra.run.dir": tmp_path / "run",
        "states": 4,
        "envs": 2,
        "every": 2,
    }
    cmd = [
        sys.executable,
        "experiments/description_sensitivity/run.py",
        *(f"{k}={v}" for k, v in overrides.items()),
    ]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    data = json.loads((tmp_path / "out" / "sensitivity.json").read_text())
    assert data["protocol"]["states"] == 4 and data["protocol"]["checkpoint"] == str(ckpt)
    assert len(data["protocol"]["checkpoint_md5"]) == 32
    assert "| FL range x0.3 | **" in out.stdout
