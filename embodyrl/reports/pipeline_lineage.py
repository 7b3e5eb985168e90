"""The lineage of an adapter that a pipeline built (``python recipes/adapter_sl.py
pipeline=<name>``, :mod:`embodyrl.training.pipeline`): one entry per stage, from the pipeline's
state file (the commands as they were run) and each stage's own records (a collection's
``card.json``, a training run's ``latest.pt``), and the training stages' metrics merged into one
CSV, oldest first (:func:`embodyrl.reports.lineage.merge_metrics`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.checkpoint import load_checkpoint
from embodyrl.data.dataset import CARD
from embodyrl.provenance import LINEAGE_FILE as LINEAGE
from embodyrl.reports.adapter_card import export_adapter, render_adapter_card
from embodyrl.reports.lineage import merge_metrics, write_lineage
from embodyrl.training.pipeline import PIPELINE_STATE, pipeline_spec, stage_folder

__all__ = ["export_pipeline_adapter", "pipeline_stages", "write_pipeline_lineage"]

LATEST, METRICS = "latest.pt", "metrics.csv"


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


def pipeline_stages(run_dir: str | Path) -> list[dict[str, Any]]:
    """The stages of a finished pipeline run, oldest first: ``stage``, ``folder``, ``command``
    and ``commits``, with a collection's counts and seconds or a training run's
    steps, stop reason and seconds.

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
        else:
            raise FileNotFoundError(f"{folder} holds neither {CARD} nor {LATEST}")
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
