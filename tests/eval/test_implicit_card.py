"""An implicit policy reads no description, so its evaluation has one row (``implicit``) and
its criteria are checked on that row; asking it for description rows, or a URMA policy for the
implicit row, is refused before any work."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from embodyrl.eval.conditions import check_criteria
from embodyrl.eval.descriptions import IMPLICIT, NOMINAL, TRUE, policy_descriptions
from embodyrl.modules.loading import load_policy
from embodyrl.reports.model_card import evaluation_lines
from embodyrl.zoo import load_policy as load_shipped

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def implicit_policy(tmp_path, make_implicit):
    return load_policy(make_implicit(tmp_path / "implicit.pt"))[0]


def test_an_implicit_policy_has_one_row(implicit_policy):
    assert policy_descriptions(implicit_policy, [TRUE, NOMINAL], given=False) == [IMPLICIT]
    assert policy_descriptions(implicit_policy, [IMPLICIT], given=True) == [IMPLICIT]
    with pytest.raises(ValueError, match="an implicit policy reads no description"):
        policy_descriptions(implicit_policy, [TRUE, NOMINAL], given=True)


def test_a_urma_policy_keeps_its_rows_and_may_not_ask_for_the_implicit_one():
    policy = load_shipped("nominal_policy")[0]
    assert policy_descriptions(policy, [TRUE, NOMINAL], given=True) == [TRUE, NOMINAL]
    with pytest.raises(ValueError, match="'implicit' is an implicit policy's row"):
        policy_descriptions(policy, [TRUE, IMPLICIT], given=True)


def test_no_criteria_give_no_verdicts():
    assert check_criteria({"nominal": {TRUE: {"survival": 1.0}}}, None) == {}


def _evaluate(checkpoint, run_dir, *extra):
    cmd = [sys.executable, "recipes/evaluate_locomotion.py", f"checkpoint={checkpoint}",
           "trials=2", "num_steps=5", "eval_conditions=[fr_leg_0.3]",
           f"hydra.run.dir={run_dir}", *extra]  # fmt: skip
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_the_recipe_evaluates_an_implicit_policy_on_its_one_row(tmp_path, make_implicit):
    checkpoint = make_implicit(tmp_path / "implicit.pt")
    out = _evaluate(checkpoint, tmp_path / "run")
    assert out.returncode == 0, out.stderr[-2000:]
    evaluation = json.loads((tmp_path / "run" / "eval.json").read_text())
    assert set(evaluation["results"]["fr_leg_0.3"]) == {IMPLICIT}
    assert evaluation["protocol"]["descriptions"] == [IMPLICIT]
    # the default criteria (fr_leg_0.3's survival and progress) are checked on that row
    assert set(evaluation["criteria"]) == {"fr_leg_0.3/survival", "fr_leg_0.3/progress_speed"}
    card = "\n".join(evaluation_lines(evaluation))
    assert "Implicit: survival" in card and "Oracle" not in card
    assert "### Acceptance criteria (the implicit policy)" in card


def test_the_recipe_refuses_description_rows_for_an_implicit_policy(tmp_path, make_implicit):
    checkpoint = make_implicit(tmp_path / "implicit.pt")
    out = _evaluate(checkpoint, tmp_path / "run", "descriptions=[true,nominal]")
    assert out.returncode != 0
    assert "an implicit policy reads no description" in out.stderr
    assert not (tmp_path / "run" / "eval_partial.json").exists()  # refused before any work
