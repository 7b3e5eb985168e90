"""The runs table: settings that tell runs apart, counters from policy.pt, outcome and the
Oracle / No Adaptation probe from eval.json, written by experiments/runs_table/run.py."""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

import torch

from embodyrl.reports.model_card import write_evaluation
from experiments.runs_table.table import run_rows, runs_lines

RECIPE = Path(__file__).resolve().parents[2] / "experiments" / "runs_table" / "run.py"


def summary(ret, half=1.0):
    return {"return": ret, "return_ci_low": ret - half, "return_ci_high": ret + half}


RESULTS = {
    "nominal_forward": {"true": summary(60.0), "nominal": summary(50.0)},  # not hard
    "fr_leg_0.3": {"true": summary(50.0), "nominal": summary(40.0)},  # Oracle above
    "payload_5kg": {"true": summary(50.0), "nominal": summary(50.5)},  # overlap
    "rl_locked": {"true": summary(40.0), "nominal": summary(45.0)},  # No Adaptation above
    "fl_locked": {"true": summary(40.0)},  # no probe: not counted
}
VERDICTS = {
    "fr_leg_0.3/survival": {"value": 0.9, "op": ">=", "threshold": 0.8, "passed": True},
    "nominal/survival": {"value": 0.5, "op": ">=", "threshold": 0.95, "passed": False},
}


def fake_run(folder, config, counters, evaluated=True):
    folder.mkdir()
    state = {
        "counters": {"resumes": 0, **counters},
        "config": config,
        "init_from": config.get("init_from"),
    }
    torch.save(state, folder / "policy.pt")
    if evaluated:
        write_evaluation(folder, RESULTS, VERDICTS)
    return folder


def fake_runs(tmp_path):
    common = {"ppo": {"lr": 1e-3, "epochs": 3}, "env": {"sensor_noise": {"enabled": True}}}
    parent = fake_run(
        tmp_path / "parent",
        {"run_name": "ppo_parent", **common},
        {"iteration": 10, "frames": 1000, "wall_clock_s": 120.0},
        evaluated=False,
    )
    child_cfg = {
        "run_name": "ppo_child",
        "init_from": str(parent / "policy.pt"),
        "ppo": {"lr": 3e-4, "epochs": 3},
        "env": {
            "sensor_noise": {"enabled": True},
            "rewards": {"scales": {"tracking_xy": 2.0, "hardware_joint_speed": -2.0}},
        },
        "randomization": {"terms": {"joint_limit_scale": {"prob": 0.15, "range": [0.1, 1.0]}}},
    }
    child = fake_run(
        tmp_path / "child", child_cfg, {"iteration": 5, "frames": 500, "wall_clock_s": 90.0}
    )
    return parent, child


def test_rows_hold_settings_counters_and_outcome(tmp_path):
    parent, child = fake_runs(tmp_path)
    data = run_rows([parent, child])
    p, c = data["runs"]
    assert (p["artifact"], p["run_name"], p["init_from"]) == ("parent", "ppo_parent", None)
    assert (p["iterations"], p["frames"], p["wall_clock_min"]) == (10, 1000, 2.0)
    # ppo.epochs is not a tracked key; sensor noise is set alike in both runs; tracking_xy is
    # its default; the range is not a scalar
    assert p["settings"] == {"ppo.lr": 1e-3}
    assert c["settings"] == {
        "ppo.lr": 3e-4,
        "randomization.terms.joint_limit_scale.prob": 0.15,
        "rewards.hardware_joint_speed": -2.0,
    }
    assert p["criteria"] is None and p["description_matters"] is None
    assert c["init_from"] == str(parent / "policy.pt")
    assert c["criteria"] == {"passed": 1, "total": 2, "failed": ["nominal/survival"]}
    assert c["description_matters"] == {
        "k": 1,
        "n": 3,
        "conditions": ["fr_leg_0.3"],
        "reversed": ["rl_locked"],
    }
    lines = runs_lines(json.loads(json.dumps(data)))  # what runs.json holds renders the same
    assert lines[0].startswith("| run | started from | settings")
    assert lines[2] == (
        "| parent (`ppo_parent`) | scratch | ppo.lr=0.001 | 10 | 1,000 | 2.0 | "
        "not evaluated (no eval.json) | - |"
    )
    assert lines[3].endswith(
        "| 5 | 500 | 1.5 | 1 of 2 criteria; fails nominal/survival | 1 of 3 (fr_leg_0.3); "
        "No Adaptation above in 1 (rl_locked) |"
    )
    assert "ppo.lr=0.0003<br>randomization.terms.joint_limit_scale.prob=0.15" in lines[3]


def test_the_recipe_writes_runs_json_that_the_results_doc_renders(tmp_path, monkeypatch, capsys):
    parent, child = fake_runs(tmp_path)
    out = tmp_path / "runs" / "runs.json"
    argv = [str(RECIPE), str(parent), str(child), "--out", str(out)]
    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.syspath_prepend(str(RECIPE.parent))  # the study imports its own modules
    runpy.run_path(str(RECIPE), run_name="__main__")
    assert json.loads(out.read_text()) == run_rows([parent, child])
    printed = capsys.readouterr().out
    assert "| parent (`ppo_parent`) | scratch |" in printed and f"wrote {out}" in printed
    assert "\n".join(runs_lines(json.loads(out.read_text()))) in printed


def test_a_run_judged_on_the_validation_seed_only_says_what_its_selection_chose(tmp_path):
    parent, _ = fake_runs(tmp_path)
    selection = {"selected": {"label": "other_run@400"}, "candidates": []}
    (parent / "selection.json").write_text(json.dumps(selection))
    row = run_rows([parent])["runs"][0]
    assert row["criteria"] == {"validation_only": True, "selected": "other_run@400"}
    assert (
        "validation seed only: no test evaluation; its selection (selection.json) chose "
        "other_run@400" in runs_lines(run_rows([parent]))[2]
    )


def test_a_run_stopped_before_its_planned_iterations_says_so(tmp_path):
    config = {"run_name": "ppo_stopped", "total_frames": 4000, "num_envs": 10, "steps_per_env": 4}
    stopped = fake_run(
        tmp_path / "stopped",
        {**config, "model": {"actor_previous_action": False}},
        {"iteration": 37, "frames": 1480, "wall_clock_s": 60.0},
        evaluated=False,
    )
    done = fake_run(
        tmp_path / "done",
        config,
        {"iteration": 100, "frames": 4000, "wall_clock_s": 60.0},
        evaluated=False,
    )
    data = run_rows([stopped, done])
    assert [r["planned_iterations"] for r in data["runs"]] == [100, 100]
    assert data["runs"][0]["settings"] == {"model.actor_previous_action": False}
    lines = runs_lines(data)
    assert "| stopped at iteration 37 of 100; not evaluated |" in lines[2]
    assert "| not evaluated (no eval.json) |" in lines[3]
