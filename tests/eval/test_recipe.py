"""The evaluation recipe end to end on a committed policy (2 trials, 5 steps): inline
conditions from the command line, both description probes, partial and final results, a card
that the card renderer regenerates from eval.json."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from embodyrl.checkpoint import load_checkpoint
from embodyrl.reports.model_card import render_card

ROOT = Path(__file__).resolve().parents[2]


def test_evaluate_then_render(tmp_path):
    export = tmp_path / "toy_export"
    cmd = [
        sys.executable,
        "recipes/evaluate_locomotion.py",
        "checkpoint=artifacts/nominal_policy/policy.pt",
        "trials=2",
        "num_steps=5",
        "eval_conditions=[fr_leg_0.3,"
        "{name: rl_locked, joint_limit_scale: {RL: 0.0}, command: {vx: 0.4}}]",
        "descriptions=[true,nominal]",
        f"hydra.run.dir={tmp_path / 'run'}",
        f"export_dir={export}",
    ]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "rl_locked" in out.stdout and "No Adaptation" in out.stdout
    evaluation = json.loads((export / "eval.json").read_text())
    assert set(evaluation["results"]) == {"fr_leg_0.3", "rl_locked"}
    assert set(evaluation["results"]["rl_locked"]) == {"true", "nominal"}
    assert evaluation["results"]["rl_locked"]["true"]["cmd_vx"] == pytest.approx(0.4)
    assert set(evaluation["criteria"]) == {"fr_leg_0.3/survival", "fr_leg_0.3/progress_speed"}
    assert evaluation["protocol"]["conditions"]["rl_locked"]["joint_limit_scale"] == {"RL": 0.0}
    source = load_checkpoint(ROOT / "artifacts/nominal_policy/policy.pt")["converted_from"]
    assert source["md5"] in evaluation["protocol"]["policy_md5s"]  # its training checkpoint's
    partial = json.loads((tmp_path / "run" / "eval_partial.json").read_text())
    assert partial["results"] == evaluation["results"]

    (export / "MODEL_CARD.md").unlink()  # the card is regenerated from eval.json alone
    render_card(export)
    assert "| rl_locked | 0.40, 0.00, 0.00 |" in (export / "MODEL_CARD.md").read_text()


def test_criteria_named_by_a_condition_set_are_that_sets(tmp_path):
    cmd = [sys.executable, "recipes/evaluate_locomotion.py",
           "checkpoint=artifacts/nominal_policy/policy.pt", "trials=2", "num_steps=5",
           "eval_conditions=[nominal_commands]", "criteria=nominal_commands",
           "descriptions=[true]", f"hydra.run.dir={tmp_path}"]  # fmt: skip
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    verdicts = json.loads((tmp_path / "eval.json").read_text())["criteria"]
    assert set(verdicts) == {
        "nominal_forward/survival", "nominal_forward/vx", "nominal_lateral/survival",
        "nominal_lateral/vy", "nominal_turning/survival", "nominal_turning/yaw_rate",
        "nominal/tracking_xy",
    }  # fmt: skip


def _evaluate(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "recipes/evaluate_locomotion.py",
           "checkpoint=artifacts/nominal_policy/policy.pt", "trials=2", "num_steps=5",
           "eval_conditions=[nominal_forward,fr_leg_0.3]", "descriptions=[true,nominal]",
           *args]  # fmt: skip
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_an_interrupted_evaluation_resumes_and_measures_only_the_rest(tmp_path):
    first = _evaluate(f"hydra.run.dir={tmp_path / 'a'}")
    assert first.returncode == 0, first.stderr[-2000:]
    whole = json.loads((tmp_path / "a" / "eval.json").read_text())["results"]
    # a run killed after its Oracle rows (one env batch: both conditions command vx 0.5)
    partial = json.loads((tmp_path / "a" / "eval_partial.json").read_text())
    partial["results"] = {c: {"true": r["true"]} for c, r in partial["results"].items()}
    run = tmp_path / "b"
    run.mkdir()
    (run / "eval_partial.json").write_text(json.dumps(partial))
    again = _evaluate(f"resume={run}", f"hydra.run.dir={tmp_path / 'c'}")
    assert again.returncode == 0, again.stderr[-2000:]
    assert "(2 kept)" in again.stdout
    measured = [line for line in again.stdout.splitlines() if ": survival " in line[:45]]
    assert len(measured) == 2 and all("No Adaptation: survival" in line for line in measured)
    assert json.loads((run / "eval.json").read_text())["results"] == whole  # as uninterrupted

    other = _evaluate(f"resume={run}", "num_steps=6", f"hydra.run.dir={tmp_path / 'd'}")
    assert other.returncode == 1
    assert "its results were measured with num_steps=5, this run has 6" in other.stderr
    missing = _evaluate(f"resume={tmp_path / 'none'}", f"hydra.run.dir={tmp_path / 'e'}")
    assert missing.returncode == 1 and "no eval_partial.json there" in missing.stderr
