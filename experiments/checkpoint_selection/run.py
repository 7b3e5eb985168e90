"""Choose one checkpoint of a run on a validation seed, never on the test trials.

python experiments/checkpoint_selection/run.py \
    'candidates=[artifacts/base_policy/policy.pt,runs/<run>/checkpoints]'

Each candidate is evaluated on the validation seed (Oracle and No Adaptation on the hard
conditions, the Oracle on the criteria's), written to ``<out>/candidates/<label>.json`` as it
finishes (a rerun skips what is done), ranked by the rule of :mod:`ranking`,
and the result written to ``selection.json``, ``selection.md`` and ``selection.png``. Evaluate
the selected checkpoint on the test seed afterwards with ``recipes/evaluate_locomotion.py``.
"""

from __future__ import annotations

import dataclasses
import json
import shlex
import sys
from pathlib import Path

import hydra
from candidates import (
    candidate_label,
    candidate_paths,
    check_validation_seed,
    checkpoint_iteration,
    evaluate_candidate,
)
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from ranking import plot_selection, score_candidate, select, selection_table
from tqdm import tqdm

from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.eval.conditions import as_conditions
from embodyrl.eval.metrics import FailureRule
from embodyrl.io import atomic_write
from embodyrl.provenance import git_commit
from embodyrl.tasks.band import EvaluationBand


@hydra.main(config_path=".", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    check_validation_seed(cfg.seed, cfg.test_seed)
    paths = candidate_paths(to_plain(cfg.candidates))
    band = None if cfg.band is None else dataclass_from_dict(EvaluationBand, cfg.band, "band")
    rule = dataclass_from_dict(FailureRule, cfg.failure, "failure")
    hard_conditions = as_conditions(to_plain(cfg.hard_conditions))
    hard = [c.name for c in hard_conditions]
    conditions = to_plain(cfg.criteria_conditions)
    criteria = to_plain(cfg.criteria)
    out = Path(cfg.out_dir or HydraConfig.get().runtime.output_dir)
    protocol = {
        "seed": cfg.seed,
        "trials": cfg.trials,
        "num_steps": cfg.num_steps,
        "band": None if band is None else dataclasses.asdict(band),
        "failure": dataclasses.asdict(rule),
        "hard_conditions": hard,
        "conditions": conditions,
        "criteria": criteria,
    }
    evaluations, scores = [], []
    for path in tqdm(paths, desc="candidates", unit="ckpt"):
        iteration = checkpoint_iteration(path)
        label = candidate_label(path, iteration)
        ev = evaluate_candidate(
            path,
            out / "candidates" / f"{label}.json",
            conditions=conditions,
            hard=hard_conditions,
            criteria=criteria,
            trials=cfg.trials,
            seed=cfg.seed,
            num_steps=cfg.num_steps,
            band=band,
            rule=rule,
            protocol=protocol,
        )
        score = score_candidate(label, str(path), iteration, ev["results"], ev["criteria"], hard)
        tqdm.write(
            f"{label}: {score.criteria_passed}/{score.criteria_total} criteria, Oracle above "
            f"No Ad. on {score.wins}, below on {score.reversals}, mean gap {score.mean_gap:+.1f}"
        )
        evaluations.append(ev)
        scores.append(score)
    best = select(scores)
    table = selection_table(scores, best)
    summary = {
        "command": shlex.join(["python", *sys.argv]),
        "commit": git_commit(),
        "protocol": protocol,
        "rule": "criteria passed, then Oracle-above-No-Adaptation wins, then fewest reversals, "
        "then mean return gap; ties to the earlier candidate",
        "candidates": [dataclasses.asdict(s) for s in scores],
        "selected": dataclasses.asdict(best),
    }
    atomic_write(out / "selection.json", json.dumps(summary, indent=2) + "\n")
    atomic_write(out / "selection.md", "\n".join(table) + "\n")
    png = plot_selection(evaluations, scores, hard, out / "selection.png")
    print("\n".join(table))
    print(f"\nselected: {best.label} ({best.checkpoint})\nwrote {out / 'selection.json'}, {png}")


if __name__ == "__main__":
    main()
