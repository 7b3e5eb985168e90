"""The lineage of a model that a pipeline built (``pipeline=<name>`` of ``recipes/adapter_sl.py``
or ``recipes/ppo_urma.py``, :mod:`embodyrl.training.pipeline`): one entry per stage, from the
pipeline's state file (the commands as they were run) and each stage's own records (a
collection's ``card.json``, an adapter run's ``latest.pt``, a PPO run's
``checkpoints/latest.pt``), and the training stages' metrics merged into one CSV, oldest first
(:func:`embodyrl.reports.lineage.merge_metrics`). A PPO pipeline's first stage may start from a
shipped policy: that policy's frozen lineage comes first.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.checkpoint import CHECKPOINTS, LATEST, load_checkpoint, run_latest
from embodyrl.data.dataset import CARD
from embodyrl.inference import convert_checkpoint
from embodyrl.provenance import LINEAGE_FILE as LINEAGE
from embodyrl.provenance import lineage, lineage_entry, machines_of, parent_of
from embodyrl.reports.adapter_card import export_adapter, render_adapter_card
from embodyrl.reports.lineage import merge_metrics, plot_lineage, write_lineage
from embodyrl.reports.model_card import render_card
from embodyrl.training.pipeline import PIPELINE_STATE, pipeline_spec, stage_folder

__all__ = [
    "export_pipeline_adapter",
    "export_pipeline_policy",
    "pipeline_stages",
    "write_pipeline_lineage",
]

METRICS = "metrics.csv"
CURVE = "learning_curve.png"  # the card's whole-lineage learning curve


def _collect_entry(folder: Path) -> dict[str, Any]:
    data = json.loads((folder / CARD).read_text())
    return {"commits": data.get("commits", []), "counts": data["counts"],
            "collect_seconds": data.get("collect_seconds")}  # fmt: skip


def _train_entry(folder: Path) -> dict[str, Any]:
    latest = load_checkpoint(folder / LATEST)
    return {
        "commits": latest.get("commits", []),
        "steps": int(latest["step"]),
        "stopped": latest.get("stopped"),
        "wall_clock_s": latest.get("wall_clock_s"),
    }


def _ppo_entry(folder: Path) -> dict[str, Any]:
    """A PPO stage's lineage entry (as :func:`embodyrl.provenance.lineage` writes one)."""
    state = load_checkpoint(run_latest(folder))
    parent = parent_of(state)
    return {"commits": state.get("commits", []), **lineage_entry(state), **machines_of(state),
            **({"init_from": str(parent)} if parent else {})}  # fmt: skip


def pipeline_stages(run_dir: str | Path) -> list[dict[str, Any]]:
    """The stages of a finished pipeline run, oldest first: ``stage``, ``folder``, ``command``
    and ``commits``, with a collection's counts and seconds, an adapter run's steps, stop
    reason and seconds, or a PPO run's lineage entry (run name, counters, ``init_from``).

    Raises:
        FileNotFoundError: ``run_dir`` holds no pipeline state, or a stage's records are gone.
        ValueError: a stage has not finished (the message names it).
    """
    run = Path(run_dir)
    path = run / PIPELINE_STATE
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: {run} is not a pipeline run folder")
    state = json.loads(path.read_text())
    undone = [s for s in state["stages"] if s not in state["done"]]
    if undone:
        raise ValueError(f"pipeline {run} has unfinished stages {undone}: run it to its end first")
    stages = []
    for index, name in enumerate(state["stages"]):
        folder = stage_folder(run, index, name)
        if (folder / CARD).is_file():
            records = _collect_entry(folder)
        elif (folder / LATEST).is_file():
            records = _train_entry(folder)
        elif run_latest(folder).is_file():
            records = _ppo_entry(folder)
        else:
            raise FileNotFoundError(
                f"{folder} holds neither {CARD}, {LATEST} nor {CHECKPOINTS}/{LATEST}"
            )
        stages.append({"stage": name, "folder": str(folder), "command": state["commands"][name],
                       **records})  # fmt: skip
    return stages


def write_pipeline_lineage(run_dir: str | Path, out_dir: str | Path, rebuild: str) -> Path:
    """Write ``out_dir/lineage.json`` (``rebuild`` and :func:`pipeline_stages`) and
    ``out_dir/metrics.csv`` (the training stages' metrics merged, oldest first)."""
    out = Path(out_dir)
    stages = pipeline_stages(run_dir)
    merge_metrics([Path(s["folder"]) / METRICS for s in stages if "steps" in s], out / METRICS)
    return write_lineage(out / LINEAGE, rebuild, stages)


def export_pipeline_adapter(
    pipeline: str | Mapping[str, Any], out_dir: str | Path, notes: str = ""
) -> Path:
    """Export the adapter that a pipeline (its name or spec) built, its last training stage's
    ``best.pt``, to ``out_dir`` with the pipeline's lineage and merged metrics; returns the
    card's path."""
    spec = pipeline_spec(pipeline) if isinstance(pipeline, str) else pipeline
    name = spec["name"]
    run = Path(spec.get("run_dir") or f"runs/pipelines/{name}")
    trained = [s for s in pipeline_stages(run) if "steps" in s]
    export_adapter(trained[-1]["folder"], out_dir, notes=notes)
    write_pipeline_lineage(run, out_dir, f"python recipes/adapter_sl.py pipeline={name}")
    return render_adapter_card(out_dir)


def _single_stage_csv(folder: Path) -> Path | None:
    """``folder/metrics.csv`` if it is one stage's (merging a merged CSV again would restart
    its frames at every stage), else None."""
    path = folder / METRICS
    if not path.is_file():
        return None
    with open(path, newline="") as f:
        stages = {row.get("stage_index") for row in csv.DictReader(f)}
    return path if len(stages) <= 1 else None


def export_pipeline_policy(
    pipeline: str | Mapping[str, Any], out_dir: str | Path
) -> dict[str, Any]:
    """Export the policy that a PPO pipeline (its name or spec) built, its last stage's
    ``checkpoints/latest.pt``, as ``out_dir/policy.pt`` (its inference form,
    :mod:`embodyrl.inference`) with the pipeline's lineage: the rebuild command, each stage's
    name and command, after the frozen lineage of the policy its first stage started from; the
    metrics CSV merges the stages' (and that policy's, when it is one stage's), plotted as the
    learning curve against the frames and wall-clock of the whole lineage. Returns the last
    stage's checkpoint state. The card is rendered once ``eval.json`` exists."""
    spec = pipeline_spec(pipeline) if isinstance(pipeline, str) else pipeline
    name, out = spec["name"], Path(out_dir)
    run = Path(spec.get("run_dir") or f"runs/pipelines/{name}")
    stages = pipeline_stages(run)
    if any("iteration" not in s for s in stages):
        raise ValueError(f"pipeline {name!r} is not a PPO pipeline: export its adapter instead")
    last = run_latest(stages[-1]["folder"])
    out.mkdir(parents=True, exist_ok=True)
    state = load_checkpoint(last)
    convert_checkpoint(last, out / "policy.pt")
    first = load_checkpoint(run_latest(stages[0]["folder"]))
    before = list(reversed(lineage(first)))[:-1]  # the ancestors of stage 1, oldest first
    parent = stages[0].get("init_from")
    csvs = [p for p in [_single_stage_csv(Path(parent).parent)] if p] if parent else []
    merge_metrics([*csvs, *(Path(s["folder"]) / METRICS for s in stages)], out / METRICS)
    plot_lineage(out / METRICS, out / CURVE, title=f"{out.name}: pipeline={name}")
    write_lineage(out / LINEAGE, f"python recipes/ppo_urma.py pipeline={name}", [*before, *stages])
    if (out / "eval.json").is_file():
        render_card(out)
    return state
