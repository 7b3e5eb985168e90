"""Does ``pipeline=base_policy`` on a fresh clone rebuild a policy that meets the shipped card?

python experiments/base_rebuild/compare.py --clone /path/to/fresh/clone

Reads the clone's pipeline run (``runs/pipelines/base_policy/<k>_<stage>/metrics.csv``, the
last row of each stage) and its verdict (``runs/verdict/eval.json``: the card's criteria on
the last stage's checkpoint), and the shipped model's ``metrics.csv`` and ``eval.json``.
Writes ``results/summary.json`` and prints the two tables of the README: per stage the
frames, training seconds, frames/s, training return and xy tracking, rebuild against shipped;
per criterion the value and verdict of each.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.reports.tables import markdown_table

ROOT = Path(__file__).resolve().parents[2]
RESULTS = Path(__file__).resolve().parent / "results"
SHIPPED = ROOT / "artifacts" / "base_policy"
COLUMNS = {"frames": "frames", "wall_clock_s": "wall_clock_s",
           "return": "train/episode_return", "tracking_xy": "train/tracking_xy"}  # fmt: skip


def _stage_row(last: Mapping[str, str]) -> dict[str, float]:
    row = {k: float(last[c]) for k, c in COLUMNS.items()}
    row["frames_per_s"] = row["frames"] / row["wall_clock_s"] if row["wall_clock_s"] else 0.0
    return row


def rebuilt_stages(pipeline_dir: Path) -> dict[str, dict[str, float]]:
    """Each finished or started stage's last metrics row, in pipeline order."""
    stages = {}
    for d in sorted(p for p in pipeline_dir.iterdir() if (p / "metrics.csv").is_file()):
        rows = list(csv.DictReader((d / "metrics.csv").open()))
        if rows:
            stages[d.name] = _stage_row(rows[-1])
    return stages


def shipped_stages(metrics_csv: Path) -> list[dict[str, float]]:
    """The shipped lineage's stages (merged ``metrics.csv``, ``stage_index``), oldest first."""
    last: dict[int, Mapping[str, str]] = {}
    for row in csv.DictReader(metrics_csv.open()):
        last[int(row["stage_index"])] = row
    return [_stage_row(last[i]) for i in sorted(last)]


def summary(
    rebuilt: Mapping[str, Mapping[str, float]],
    shipped: list[Mapping[str, float]],
    verdict: Mapping[str, Any] | None,
    card: Mapping[str, Any],
) -> dict[str, Any]:
    """Stages side by side, the totals, and every card criterion for both policies."""
    if len(rebuilt) > len(shipped):
        raise ValueError(
            f"the rebuild has {len(rebuilt)} stages, the shipped lineage {len(shipped)}"
        )
    stages = [{"stage": name, "rebuilt": row, "shipped": shipped[i]}
              for i, (name, row) in enumerate(rebuilt.items())]  # fmt: skip
    criteria = {
        name: {"shipped": c, "rebuilt": (verdict or {}).get("criteria", {}).get(name)}
        for name, c in card["criteria"].items()
    }
    met = [c["rebuilt"]["passed"] for c in criteria.values() if c["rebuilt"] is not None]
    return {
        "stages": stages,
        "stages_done": len(rebuilt),
        "stages_total": len(shipped),
        **{
            key: {k: sum(s[k][key] for s in stages) for k in ("rebuilt", "shipped")}
            for key in ("wall_clock_s", "frames")
        },  # fmt: skip
        "criteria": criteria,
        "criteria_met": sum(met) if verdict else None,
        "criteria_total": len(criteria),
        "protocol": (verdict or {}).get("protocol", {}),
    }


#: The stage table's columns: (heading, key, format), each cell "rebuilt / shipped".
STAGE_COLUMNS = [("frames", "frames", ",.0f"), ("training s", "wall_clock_s", ",.0f"),
                 ("frames/s", "frames_per_s", ",.0f"), ("return", "return", ".1f"),
                 ("xy tracking", "tracking_xy", ".2f")]  # fmt: skip


def markdown(result: Mapping[str, Any]) -> str:
    """The README's tables from a summary."""
    stage_rows = [
        [
            s["stage"],
            *(f"{s['rebuilt'][k]:{f}} / {s['shipped'][k]:{f}}" for _, k, f in STAGE_COLUMNS),
        ]
        for s in result["stages"]
    ]
    criteria_rows = []
    for name, c in result["criteria"].items():
        o, r = c["shipped"], c["rebuilt"]
        got = "not run" if r is None else f"{r['value']:.3f} ({'met' if r['passed'] else 'missed'})"
        criteria_rows.append([name, f"{o['op']} {o['threshold']}", f"{o['value']:.3f}", got])
    w = result["wall_clock_s"]
    lines = [
        *markdown_table(["stage", *(h for h, _, _ in STAGE_COLUMNS)], stage_rows),
        "",
        "Each cell: rebuilt / shipped. Training time, the stages above: "
        f"{w['rebuilt'] / 3600:.2f} h rebuilt, {w['shipped'] / 3600:.2f} h shipped.",
        "",
        *markdown_table(["criterion", "threshold", "shipped", "rebuilt"], criteria_rows),
    ]
    if result["criteria_met"] is not None:
        met, total = result["criteria_met"], result["criteria_total"]
        lines.append(f"\nRebuilt: {met} of {total} criteria met.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clone", type=Path, required=True, help="the fresh clone that ran it")
    parser.add_argument("--out", type=Path, default=RESULTS / "summary.json")
    args = parser.parse_args(argv)
    pipeline_dir = args.clone / "runs" / "pipelines" / "base_policy"
    if not pipeline_dir.is_dir():
        raise SystemExit(f"error: {pipeline_dir} does not exist (run the pipeline in the clone)")
    verdict_path = args.clone / "runs" / "verdict" / "eval.json"
    verdict = json.loads(verdict_path.read_text()) if verdict_path.is_file() else None
    card = json.loads((SHIPPED / "eval.json").read_text())
    shipped = shipped_stages(SHIPPED / "metrics.csv")
    result = summary(rebuilt_stages(pipeline_dir), shipped, verdict, card)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(markdown(result))
    return result


if __name__ == "__main__":
    main()
