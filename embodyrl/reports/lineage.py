"""A shipped model's lineage: the stages that built it, their commands and commits, and one
metrics CSV over all of them (for the whole-lineage learning curve).

``lineage.json`` is ``{"rebuild": <one command>, "stages": [...]}``, the stages oldest first,
each with its run name, the command that ran it, the commits it ran at, its counters and the
commit where its own checkpoint was last in the tree. ``metrics.csv`` stacks the stages' CSVs
with ``stage_index`` and the frames and wall-clock counted from the first stage.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from embodyrl.eval.plots import plot_learning_curves
from embodyrl.io import atomic_write

__all__ = ["LINEAGE_COLUMNS", "merge_metrics", "plot_lineage", "read_lineage", "write_lineage"]

#: The columns kept in the merged CSV (those a stage lacks stay empty).
LINEAGE_COLUMNS = (
    "step", "frames", "wall_clock_s", "lr", "train/episode_return", "train/episode_length",
    "train/termination_rate", "train/tracking_xy", "loss/kl", "loss/entropy",
    "embodiment/curriculum_level_mean", "eval/return", "eval/survival", "eval/tracking_xy",
    "eval/heading_deviation_rad", "train/loss", "val/rmse_all_norm",
)  # fmt: skip
_ADDED = ("stage_index", "lineage_frames", "lineage_wall_clock_s", "lineage_step")


def merge_metrics(csvs: Sequence[str | Path], out: str | Path) -> Path:
    """Stack the stages' metrics CSVs (oldest first) into ``out``: :data:`LINEAGE_COLUMNS`
    plus ``stage_index`` and the frames, wall-clock and steps counted over the lineage."""
    rows: list[dict[str, Any]] = []
    offsets = {"frames": 0.0, "wall_clock_s": 0.0, "step": 0.0}
    for index, path in enumerate(csvs):
        with open(path, newline="") as f:
            stage = list(csv.DictReader(f))
        last = dict.fromkeys(offsets, 0.0)
        for row in stage:
            kept = {k: row.get(k, "") for k in LINEAGE_COLUMNS}
            kept["stage_index"] = index
            for key, added in zip(offsets, ("lineage_frames", "lineage_wall_clock_s",
                                            "lineage_step"), strict=True):  # fmt: skip
                value = float(row[key]) if row.get(key) not in (None, "") else None
                kept[added] = "" if value is None else offsets[key] + value
                last[key] = value if value is not None else last[key]
            rows.append(kept)
        for key in offsets:
            offsets[key] += last[key]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=[*_ADDED, *LINEAGE_COLUMNS])
    writer.writeheader()
    writer.writerows(rows)
    return atomic_write(out, buffer.getvalue())


def plot_lineage(csv_path: str | Path, out_png: str | Path, title: str) -> Path:
    """The whole-lineage learning curve (against frames and wall-clock from the first stage)."""
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    candidates = ("train/episode_return", "train/tracking_xy", "eval/return", "val/rmse_all_norm")
    y = [k for k in candidates if any(r.get(k) for r in rows)]
    x = ("lineage_frames", "lineage_wall_clock_s") if rows and rows[0].get("lineage_frames") else (
        "lineage_step", "lineage_wall_clock_s")  # fmt: skip
    return plot_learning_curves(csv_path, out_png, y_keys=y, x_keys=x, title=title)


def write_lineage(out: str | Path, rebuild: str, stages: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``lineage.json`` (``stages`` oldest first)."""
    body = {"rebuild": rebuild, "stages": [dict(s) for s in stages]}
    return atomic_write(out, json.dumps(body, indent=2) + "\n")


def read_lineage(path: str | Path) -> dict[str, Any]:
    """A ``lineage.json`` as ``{"rebuild", "stages"}`` (an older file, a bare list of runs
    newest first, is turned around)."""
    data = json.loads(Path(path).read_text())
    if isinstance(data, list):
        return {"rebuild": None, "stages": list(reversed(data))}
    return data
