"""Every evaluation setting is checked before the first env step (issue 25, 7): a periodic
evaluation's condition whose command no env accepts stops the PPO recipe before training;
the evaluator refuses unknown videos, an unwritable export_dir and malformed criteria before
evaluating anything."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from embodyrl.eval.checks import check_condition_envs, check_criteria_spec, named_conditions

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "artifacts" / "nominal_policy" / "policy.pt"
FAST = "{name: sprint, command: {vx: 50}}"


def run(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}
    cmd = [sys.executable, str(ROOT / "recipes" / script), *args]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_a_command_no_env_accepts_is_named_before_any_env_is_built():
    with pytest.raises(ValueError, match=r"eval\.conditions: condition 'sprint'.*commands\.vx"):
        sprint = {"name": "sprint", "command": {"vx": 50}}  # FAST, as Python values
        check_condition_envs("eval.conditions", named_conditions("x", [sprint]), {})
    with pytest.raises(ValueError, match=r"videos=\['bogus'\] is not allowed: unknown condition"):
        named_conditions("videos", ["bogus"])


@pytest.mark.parametrize(
    "criteria, message",
    [
        ({"nominal": {"survival": "about 0.9"}}, r"criteria\.nominal\.survival='about 0\.9'"),
        ({"nominal": ">= 0.9"}, r"criteria\.nominal='>= 0\.9' is not allowed"),
        (["survival"], r"criteria=\['survival'\] is not allowed"),
    ],
)
def test_malformed_criteria_are_named(criteria, message):
    with pytest.raises(ValueError, match=message):
        check_criteria_spec(criteria)


def test_the_ppo_recipe_refuses_a_seed_that_is_not_an_integer_before_anything(tmp_path):
    out = run("ppo_urma.py", "preset=smoke", "seed=abc", f"hydra.run.dir={tmp_path / 'r'}",
              cwd=tmp_path)  # fmt: skip
    assert out.returncode != 0 and "seed='abc': allowed an integer >= 0" in out.stderr
    assert "TypeError" not in out.stderr


def test_the_ppo_recipe_refuses_the_condition_before_training(tmp_path):
    run_dir = tmp_path / "run"
    args = ["preset=smoke", "logging.wandb_mode=disabled", f"eval.conditions=[{FAST}]"]
    out = run("ppo_urma.py", *args, f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert out.returncode != 0 and "condition 'sprint'" in out.stderr, out.stderr[-3000:]
    assert "commands.vx" in out.stderr
    assert not (run_dir / "metrics.csv").exists() and not (run_dir / "checkpoints").exists()


@pytest.mark.parametrize(
    "override, message",
    [
        ("videos=[bogus]", "videos=['bogus'] is not allowed"),
        ("export_dir={file}/sub", "export_dir="),
        ("criteria={nominal: {survival: high}}", "criteria.nominal.survival='high'"),
        ("criteria=walking", "condition set 'walking' has no criteria"),
        (f"eval_conditions=[{FAST}]", "condition 'sprint' is not allowed"),
        ("eval_conditions=[]", "eval_conditions=[] is not allowed: name at least one"),
        ("video_steps=0", "video_steps=0: allowed an integer >= 1"),
        ("seed=abc", "seed='abc': allowed an integer >= 0"),
        ("lineage_parent=nowhere.pt", "lineage_parent='nowhere.pt': no such checkpoint file"),
    ],
)
def test_the_evaluator_refuses_bad_settings_before_evaluating(tmp_path, override, message):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    run_dir = tmp_path / "run"
    args = [f"checkpoint={POLICY}", "trials=2", "num_steps=5", f"hydra.run.dir={run_dir}"]
    override = override.replace("{file}", str(blocker))
    out = run("evaluate_locomotion.py", *args, override, cwd=tmp_path)
    assert out.returncode != 0 and message in out.stderr, out.stderr[-3000:]
    assert not (run_dir / "eval_partial.json").exists()  # nothing was evaluated
