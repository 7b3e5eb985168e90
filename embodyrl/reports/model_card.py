"""Export a trained run as a small, self-describing artifact folder with a model card."""

from __future__ import annotations

import csv
import json
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from embodyrl.eval.plots import plot_learning_curves
from embodyrl.provenance import git_commit, lineage

CURVE_KEYS = ("eval/return", "eval/tracking_xy", "train/episode_return", "train/tracking_xy")


def _table(results: Mapping[str, Mapping[str, float]]) -> list[str]:
    metrics = list(next(iter(results.values())))
    lines = ["| condition | " + " | ".join(metrics) + " |", "|---" * (len(metrics) + 1) + "|"]
    for name, row in results.items():
        lines.append(f"| {name} | " + " | ".join(f"{row[m]:.3f}" for m in metrics) + " |")
    return lines


def _lineage_lines(chain: list[dict[str, Any]]) -> list[str]:
    if len(chain) < 2:
        return []
    lines = [
        "## Lineage (each run started from the weights of the next one down)",
        "| run | started from | iterations | frames | wall-clock (min) | resumes |",
        "|---|---|---|---|---|---|",
    ]
    for run in chain:
        if run.get("missing"):
            lines.append(f"| `{run['run_name']}` (not found) | | | | | |")
            continue
        lines.append(
            f"| {run['run_name']} | `{run.get('init_from', '-')}` | {run['iteration']} | "
            f"{run['frames']:,} | {run['wall_clock_s'] / 60:.1f} | {run['resumes']} |"
        )
    found = [r for r in chain if not r.get("missing")]
    lines += [
        "",
        f"From scratch: {sum(r['frames'] for r in found):,} frames, "
        f"{sum(r['wall_clock_s'] for r in found) / 60:.1f} min of training, "
        f"{sum(r['resumes'] for r in found)} resumes.",
        "",
    ]
    return lines


def export_run(
    checkpoint: str | Path,
    out_dir: str | Path,
    results: Mapping[str, Mapping[str, float]],
    verdicts: Mapping[str, bool],
    notes: str = "",
    videos: Sequence[str | Path] = (),
) -> Path:
    """Copy the checkpoint, its metrics CSV and a learning-curve PNG to ``out_dir`` and write
    ``MODEL_CARD.md`` and ``eval.json`` beside them. Returns the card's path."""
    import torch

    checkpoint, out = Path(checkpoint), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    state: dict[str, Any] = torch.load(checkpoint, map_location="cpu", weights_only=False)
    shutil.copyfile(checkpoint, out / "policy.pt")
    run_dir = Path(state.get("run_dir", checkpoint.parent.parent))
    metrics_csv = run_dir / "metrics.csv"
    curve = None
    if metrics_csv.is_file():
        shutil.copyfile(metrics_csv, out / "metrics.csv")
        with open(metrics_csv, newline="") as f:
            columns = next(csv.reader(f), [])
        keys = tuple(k for k in CURVE_KEYS if k in columns)
        if keys:
            curve = plot_learning_curves(
                metrics_csv, out / "learning_curve.png", y_keys=keys, title=out.name
            )
    (out / "eval.json").write_text(json.dumps({"results": results, "criteria": verdicts}, indent=2))
    c = state["counters"]
    size_mb = (out / "policy.pt").stat().st_size / 2**20
    lines = [
        f"# Model card: {out.name}",
        "",
        notes,
        "",
        "## Training",
        *[f"- trained at commit `{c}`" for c in dict.fromkeys(state.get("commits", []))],
        f"- exported at commit `{git_commit()}`",
        f"- frames: {c['frames']:,} in {c['iteration']} PPO iterations",
        f"- wall-clock: {c['wall_clock_s'] / 60:.1f} min (training loop, all segments)",
        f"- resumes: {c['resumes']}",
        f"- checkpoint: `policy.pt` ({size_mb:.1f} MB; `resume=` it to continue training)",
        "",
        *_lineage_lines(lineage(state)),
        "## Evaluation (deterministic policy, one 20-s episode per env)",
        *_table(results),
        "",
        "## Acceptance criteria",
        *[f"- {k}: {'PASS' if v else 'FAIL'}" for k, v in verdicts.items()],
        "",
    ]
    if curve is not None:
        lines += ["## Learning curve", "", "![learning curve](learning_curve.png)", ""]
    if videos:
        lines += ["## Videos (deterministic policy, 5 s, real time)", ""]
        for video in map(Path, videos):
            if video.parent.resolve() != out.resolve():
                shutil.copyfile(video, out / video.name)
            lines += [f"{video.stem}: ![{video.stem}]({video.name})", ""]
    lines += ["## Config", "", "```yaml", yaml.safe_dump(state["config"], sort_keys=False), "```"]
    card = out / "MODEL_CARD.md"
    card.write_text("\n".join(lines))
    return card
