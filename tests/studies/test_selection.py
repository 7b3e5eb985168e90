"""Checkpoint selection on a validation seed: the rule's order, its refusals, and the recipe end
to end on two committed policies (2 trials, 5 steps), resumed without re-evaluating."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from experiments.checkpoint_selection.candidates import (
    candidate_label,
    candidate_paths,
    check_validation_seed,
)
from experiments.checkpoint_selection.ranking import score_candidate, select, selection_lines

ROOT = Path(__file__).resolve().parents[2]
HARD = ["fr_leg_0.1", "rl_locked"]


def row(ret: float, half: float = 1.0) -> dict:
    return {"return": ret, "return_ci_low": ret - half, "return_ci_high": ret + half}


def verdicts(passed: int, total: int = 3) -> dict:
    return {
        f"c{i}/m": {
            "value": 1.0 if i < passed else None,
            "op": ">=",
            "threshold": 1.0,
            "passed": i < passed,
        }
        for i in range(total)
    }


def score(label: str, fr: tuple, rl: tuple, passed: int = 3):
    results = {
        "fr_leg_0.1": {"true": row(fr[0]), "nominal": row(fr[1])},
        "rl_locked": {"true": row(rl[0]), "nominal": row(rl[1])},
    }
    return score_candidate(label, f"{label}.pt", 0, results, verdicts(passed), HARD)


def test_wins_reversals_and_gap_follow_the_intervals():
    s = score("a", fr=(110.0, 100.0), rl=(40.0, 50.0))
    assert s.wins == ["fr_leg_0.1"] and s.reversals == ["rl_locked"]
    assert s.mean_gap == pytest.approx(0.0)
    overlap = score("b", fr=(101.0, 100.0), rl=(50.0, 50.5))  # intervals of +-1 overlap
    assert overlap.wins == [] and overlap.reversals == []


def test_rule_ranks_criteria_then_wins_then_reversals_then_gap_and_ties_go_early():
    two_wins_one_failed = score("a", fr=(110.0, 100.0), rl=(60.0, 50.0), passed=2)
    one_win = score("b", fr=(110.0, 100.0), rl=(50.0, 50.0))
    one_win_reversal = score("c", fr=(110.0, 100.0), rl=(40.0, 50.0))
    assert two_wins_one_failed.failed == ["c2/m undefined (needs >= 1)"]
    assert select([two_wins_one_failed, one_win_reversal, one_win]) is one_win
    assert select([one_win_reversal, two_wins_one_failed]) is one_win_reversal
    bigger_gap = score("d", fr=(130.0, 100.0), rl=(50.0, 50.0))
    assert select([one_win, bigger_gap]) is bigger_gap
    same = score("e", fr=(110.0, 100.0), rl=(50.0, 50.0))
    assert select([one_win, same]) is one_win


def test_refusals_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="seed=123 is the test seed"):
        check_validation_seed(123, 123)
    check_validation_seed(2027, 123)
    with pytest.raises(ValueError, match=r"\['rl_locked'\] lack an Oracle or a No Adaptation"):
        score_candidate(
            "x",
            "x.pt",
            0,
            {"fr_leg_0.1": {"true": row(1), "nominal": row(1)}, "rl_locked": {"true": row(1)}},
            {},
            HARD,
        )
    with pytest.raises(ValueError, match="no candidates"):
        select([])
    with pytest.raises(FileNotFoundError, match="neither a checkpoint file nor a folder"):
        candidate_paths([tmp_path / "missing.pt"])
    with pytest.raises(FileNotFoundError, match="holds no ckpt_"):
        candidate_paths([tmp_path])
    (tmp_path / "ckpt_000020.pt").write_bytes(b"")
    (tmp_path / "ckpt_000010.pt").write_bytes(b"")
    found = candidate_paths([tmp_path])
    assert [p.name for p in found] == ["ckpt_000010.pt", "ckpt_000020.pt"]
    with pytest.raises(ValueError, match="listed twice"):
        candidate_paths([tmp_path, tmp_path / "ckpt_000010.pt"])


def test_labels_name_the_run_or_artifact_folder():
    assert candidate_label(Path("runs/x/run12/checkpoints/ckpt_000040.pt"), 40) == "run12@40"
    assert candidate_label(Path("artifacts/ppo_urma_embodiment/policy.pt"), 400) == (
        "ppo_urma_embodiment@400"
    )


def run_selection(out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [
        sys.executable,
        "experiments/checkpoint_selection/run.py",
        "candidates=[artifacts/nominal_policy/policy.pt,artifacts/base_policy/policy.pt]",
        "trials=2",
        "num_steps=5",
        "hard_conditions=[fl_locked,payload_7kg]",
        "criteria_conditions=[nominal_forward]",
        "~criteria",
        '+criteria={nominal_forward: {survival: ">= 0.5"}}',
        f"out_dir={out}",
        f"hydra.run.dir={out / 'hydra'}",
        *extra,
    ]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_recipe_selects_writes_and_resumes(tmp_path):
    out = tmp_path / "sel"
    done = run_selection(out)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((out / "selection.json").read_text())
    files = [ROOT / "artifacts" / name / "policy.pt" for name in ("nominal_policy", "base_policy")]
    iterations = [torch.load(f, weights_only=True)["counters"]["iteration"] for f in files]
    labels = [f"nominal_policy@{iterations[0]}", f"base_policy@{iterations[1]}"]
    assert [c["label"] for c in summary["candidates"]] == labels
    # the rule applied again to the candidates' written evaluations picks the same one
    written = [json.loads((out / "candidates" / f"{label}.json").read_text()) for label in labels]
    hard = ["fl_locked", "payload_7kg"]
    scores = [score_candidate(label, "-", i, ev["results"], ev["criteria"], hard)
              for label, i, ev in zip(labels, iterations, written, strict=True)]  # fmt: skip
    assert summary["selected"]["label"] == select(scores).label
    assert [c["criteria_passed"] for c in summary["candidates"]] == [
        sum(v["passed"] for v in ev["criteria"].values()) for ev in written
    ]
    assert summary["protocol"]["seed"] == 2027 and summary["protocol"]["trials"] == 2
    assert (out / "selection.png").stat().st_size > 0
    lines = "\n".join(selection_lines(summary))
    assert f"**{summary['selected']['label']}** (selected)" in lines
    assert "Validation seed 2027, 2 trials a condition" in lines
    files = sorted((out / "candidates").glob("*.json"))
    assert len(files) == 2
    ev = json.loads(files[0].read_text())
    assert set(ev["results"]) == {"fl_locked", "payload_7kg", "nominal_forward"}
    assert set(ev["results"]["fl_locked"]) == {"true", "nominal"}
    assert set(ev["results"]["nominal_forward"]) == {"true"}
    assert set(ev["criteria"]) == {"nominal_forward/survival"}
    stamps = [f.stat().st_mtime_ns for f in files]

    again = run_selection(out)  # every candidate is read back, none evaluated again
    assert again.returncode == 0, again.stderr[-2000:]
    assert [f.stat().st_mtime_ns for f in files] == stamps
    assert json.loads((out / "selection.json").read_text())["selected"] == summary["selected"]


def test_recipe_refuses_the_test_seed(tmp_path):
    done = run_selection(tmp_path / "sel", "seed=123")
    assert done.returncode != 0
    assert "seed=123 is the test seed" in done.stderr
