"""Where do the rebuilt and the shipped lineages part on the criteria the rebuild missed?

python experiments/base_rebuild/stages.py --clone /path/to/fresh/clone --stages 4 5 6 7 8

Evaluates each named stage's last checkpoint of both lineages on the card's conditions of the
missed criteria (``nominal_forward``, ``nominal_lateral``: the card's protocol, 100 trials,
seed 123, the true description) with ``recipes/evaluate_locomotion.py``. The shipped stages'
checkpoints are read from git where the shipped lineage says they were committed
(``checkpoint_in_tree_at``). An evaluation that exists is not rerun. Writes
``results/stages.json``: per stage and lineage each criterion's value and verdict, and prints
them as a table (rebuilt / shipped; a missed criterion in bold).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.reports.tables import markdown_table

ROOT = Path(__file__).resolve().parents[2]
RESULTS = Path(__file__).resolve().parent / "results"
RUNS = ROOT / "runs" / "studies" / "base_rebuild"
#: The card's criteria that the rebuild missed, with their conditions (configs/conditions).
CRITERIA = {"nominal_forward": {"heading_deviation_rad": "<= 0.1745", "vx": ">= 0.4"},
            "nominal_lateral": {"vy": ">= 0.2"}}  # fmt: skip


def shipped_checkpoint(stage: Mapping[str, Any], out: Path) -> Path:
    """The shipped lineage's checkpoint of ``stage``, written out of git once."""
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        blob = subprocess.run(["git", "show", stage["checkpoint_in_tree_at"]], cwd=ROOT,
                              capture_output=True, check=True).stdout  # fmt: skip
        out.write_bytes(blob)
    return out


def eval_command(checkpoint: Path, run_dir: Path) -> list[str]:
    criteria = ", ".join(f"{c}: {{{', '.join(f'{m}: {t!r}' for m, t in ms.items())}}}"
                         for c, ms in CRITERIA.items())  # fmt: skip
    return [sys.executable, "recipes/evaluate_locomotion.py", f"checkpoint={checkpoint}",
            f"eval_conditions=[{','.join(CRITERIA)}]", "descriptions=[true]", "~criteria",
            f"+criteria={{{criteria}}}", f"hydra.run.dir={run_dir}"]  # fmt: skip


def evaluate(checkpoint: Path, run_dir: Path) -> dict[str, Any]:
    """The card's missed criteria on ``checkpoint`` (cached in ``run_dir``)."""
    out = run_dir / "eval.json"
    if not out.is_file():
        subprocess.run(eval_command(checkpoint, run_dir), cwd=ROOT, check=True)
    criteria = json.loads(out.read_text())["criteria"]
    return {k: {"value": v["value"], "passed": v["passed"]} for k, v in criteria.items()}


def markdown(result: Mapping[str, Mapping[str, Any]]) -> str:
    """One row per stage: each criterion's value rebuilt / shipped, a missed one in bold."""
    names = {f"{c}/{m}": t for c, ms in CRITERIA.items() for m, t in ms.items()}

    def cell(v: Mapping[str, Any]) -> str:
        return f"{v['value']:.3f}" if v["passed"] else f"**{v['value']:.3f}**"

    head = [f"{n} ({threshold})" for n, threshold in names.items()]
    rows = [[stage, *(f"{cell(by['rebuilt'][n])} / {cell(by['shipped'][n])}" for n in names)]
            for stage, by in sorted(result.items())]  # fmt: skip
    return "\n".join(markdown_table(["stage", *head], rows))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clone", type=Path, required=True, help="the fresh clone that ran it")
    parser.add_argument("--stages", type=int, nargs="+", default=[4, 5, 6, 7, 8])
    args = parser.parse_args(argv)
    shipped = json.loads((ROOT / "artifacts" / "base_policy" / "lineage.json").read_text())
    rebuilt_dirs = sorted((args.clone / "runs" / "pipelines" / "base_policy").glob("[0-9]_*"))
    result = {}
    for k in args.stages:
        if not 1 <= k <= len(rebuilt_dirs):
            raise SystemExit(f"error: stage {k} is not in 1..{len(rebuilt_dirs)}")
        stage, name = shipped["stages"][k - 1], rebuilt_dirs[k - 1].name
        ckpts = {"rebuilt": rebuilt_dirs[k - 1] / "checkpoints" / "latest.pt",
                 "shipped": shipped_checkpoint(stage, RUNS / "shipped" / f"{name}.pt")}  # fmt: skip
        result[name] = {who: evaluate(p, RUNS / who / name) for who, p in ckpts.items()}
        print(name, json.dumps(result[name]))
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "stages.json").write_text(json.dumps(result, indent=1) + "\n")
    print(markdown(result))
    return result


if __name__ == "__main__":
    main()
