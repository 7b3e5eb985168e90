"""Evaluate a run's candidate checkpoints on a validation seed, never on the test trials (issue 11).

Which hard conditions the description helps on moves between checkpoints of one run by more
than a change of settings moves it (docs/base_policy.md, runs 7-13), so judging a run by its
last checkpoint, or choosing among checkpoints on the test evaluation (seed 123), flatters it.
Here each candidate is evaluated as ``recipes/evaluate_locomotion.py`` does (the same
conditions, band and failure rule) but on a *validation* seed that must differ from the test
seed; ``ranking.py`` beside it ranks them, and the test evaluation then runs once, on the
selected checkpoint.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from embodyrl.checkpoint import load_checkpoint
from embodyrl.eval.conditions import as_conditions, check_criteria, evaluate_conditions
from embodyrl.eval.descriptions import NOMINAL, TRUE
from embodyrl.eval.metrics import FailureRule
from embodyrl.io import atomic_write, file_md5
from embodyrl.modules.loading import load_policy
from embodyrl.tasks.band import EvaluationBand


def check_validation_seed(seed: int, test_seed: int) -> None:
    """Refuse a validation seed equal to the test seed: the selection would see the test trials."""
    if seed == test_seed:
        raise ValueError(
            f"seed={seed} is the test seed (test_seed={test_seed}): the selection must not see "
            "the test trials; pick any other seed"
        )


def candidate_paths(entries: Sequence[str | Path]) -> list[Path]:
    """Checkpoint files, and for a folder every ``ckpt_*.pt`` in it (iteration order), in order."""
    paths: list[Path] = []
    for entry in map(Path, entries):
        if entry.is_dir():
            found = sorted(entry.glob("ckpt_*.pt"))
            if not found:
                raise FileNotFoundError(f"candidate folder {entry} holds no ckpt_*.pt files")
            paths += found
        elif entry.is_file():
            paths.append(entry)
        else:
            raise FileNotFoundError(f"candidate {entry} is neither a checkpoint file nor a folder")
    if len(set(paths)) != len(paths):
        raise ValueError(f"a candidate is listed twice: {[str(p) for p in paths]}")
    return paths


def candidate_label(path: Path, iteration: int) -> str:
    """``<run or artifact folder>@<iteration>``: tells candidates of several runs apart."""
    folder = path.parent.parent if path.parent.name == "checkpoints" else path.parent
    return f"{folder.name}@{iteration}"


def evaluate_candidate(
    checkpoint: str | Path,
    out_file: str | Path,
    *,
    conditions: Sequence[Any],
    hard: Sequence[Any],
    criteria: Mapping[str, Mapping[str, Any]],
    trials: int,
    seed: int,
    num_steps: int | None,
    band: EvaluationBand | None,
    rule: FailureRule,
    protocol: Mapping[str, Any],
) -> dict[str, Any]:
    """Evaluate one candidate (Oracle only on ``conditions``, Oracle and No Adaptation on
    ``hard``) and write it to ``out_file``; a file already there from the same checkpoint and
    protocol is read back instead (a killed selection resumes)."""
    out_file = Path(out_file)
    md5 = file_md5(checkpoint)
    protocol = {**protocol, "checkpoint": str(checkpoint), "checkpoint_md5": md5}
    if out_file.is_file():
        done = json.loads(out_file.read_text())
        if done.get("protocol") == json.loads(json.dumps(protocol)):
            return done
    policy, state = load_policy(checkpoint)
    env_cfg = state["config"].get("env")
    hard_names = {c.name for c in as_conditions(hard)}
    others = [c for c in as_conditions(conditions) if c.name not in hard_names]
    kwargs = dict(
        trials=trials, seed=seed, num_steps=num_steps, env_cfg=env_cfg, band=band, rule=rule
    )
    results = dict(evaluate_conditions(policy, hard, descriptions=[TRUE, NOMINAL], **kwargs))
    if others:
        results.update(evaluate_conditions(policy, others, descriptions=[TRUE], **kwargs))
    verdicts = check_criteria(results, criteria)
    evaluation = {"protocol": protocol, "results": results, "criteria": verdicts}
    out_file.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out_file, json.dumps(evaluation, indent=2))
    return json.loads(out_file.read_text())  # as a resumed run reads it (JSON types)


def checkpoint_iteration(path: str | Path) -> int:
    """The training iteration a checkpoint was saved at (its counters)."""
    return int(load_checkpoint(path)["counters"]["iteration"])


__all__ = [
    "candidate_label",
    "candidate_paths",
    "check_validation_seed",
    "checkpoint_iteration",
    "evaluate_candidate",
]
