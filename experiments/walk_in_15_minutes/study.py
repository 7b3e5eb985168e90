"""Does ``make train`` walk within its 15-minute cap? Seeds in turn, each evaluated honestly.

python experiments/walk_in_15_minutes/study.py            # seeds 0 1 2, then the summary
python experiments/walk_in_15_minutes/study.py --seeds 3 4

Each seed is ``make train ARGS="seed=<s> run_name=walk15_seed<s>"`` (``preset=nominal``, its
15-minute cap and criteria stop), then ``recipes/evaluate_locomotion.py`` on its last
checkpoint with the walking criteria (100 trials, seed 123, the 15 rad/s rule, the true
description). A seed whose evaluation exists is not rerun. ``results/summary.json``: per seed
the frames, iterations and minutes from the checkpoint's counters and every criterion.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUNS = ROOT / "runs" / "walk15"
RESULTS = Path(__file__).resolve().parent / "results"


def train_command(seed: int) -> list[str]:
    args = f"seed={seed} run_name=walk15_seed{seed} logging.wandb_mode=disabled"
    return ["make", "train", f"ARGS={args}"]


def eval_command(checkpoint: Path, seed: int) -> list[str]:
    return [str(ROOT / ".venv/bin/python"), "recipes/evaluate_locomotion.py",
            f"checkpoint={checkpoint}", "eval_conditions=[nominal_commands]",
            "criteria=nominal_commands", "descriptions=[true]",
            f"hydra.run.dir={RUNS / f'eval_seed{seed}'}"]  # fmt: skip


def last_checkpoint(seed: int) -> Path | None:
    found = sorted((ROOT / "runs" / f"walk15_seed{seed}").glob("*/checkpoints/latest.pt"))
    return found[-1] if found else None


def seed_row(seed: int, evaluation: dict, counters: dict) -> dict:
    """One seed's row: the run's counters and each criterion's value and verdict."""
    criteria = evaluation["criteria"]
    return {
        "seed": seed,
        "iterations": counters["iteration"],
        "frames": counters["frames"],
        "minutes": round(counters["wall_clock_s"] / 60, 2),
        "criteria_met": sum(v["passed"] for v in criteria.values()),
        "criteria_total": len(criteria),
        "criteria": {k: {"value": v["value"], "passed": v["passed"]} for k, v in criteria.items()},
        "trials": {c: r["true"]["trials"] for c, r in evaluation["results"].items()},
    }


def summary(rows: Iterable[dict]) -> dict:
    rows = list(rows)
    return {"seeds": rows, "walked": sum(r["criteria_met"] == r["criteria_total"] for r in rows)}


def run_seed(seed: int) -> dict:
    from embodyrl.checkpoint import load_checkpoint

    evaluation = RUNS / f"eval_seed{seed}" / "eval.json"
    if not evaluation.is_file():
        if last_checkpoint(seed) is None:
            subprocess.run(train_command(seed), cwd=ROOT, check=True)
        subprocess.run(eval_command(last_checkpoint(seed), seed), cwd=ROOT, check=True)
    counters = load_checkpoint(last_checkpoint(seed))["counters"]
    return seed_row(seed, json.loads(evaluation.read_text()), counters)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    out = summary(run_seed(s) for s in args.seeds)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "summary.json").write_text(json.dumps(out, indent=1) + "\n")
    for r in out["seeds"]:
        print(f"seed {r['seed']}: {r['frames']:,} frames, {r['minutes']} min, "
              f"{r['criteria_met']}/{r['criteria_total']} criteria")  # fmt: skip
    print(f"walked: {out['walked']} of {len(out['seeds'])}")


if __name__ == "__main__":
    main()
