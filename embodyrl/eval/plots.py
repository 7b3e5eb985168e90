"""Learning-curve plots from a ``RunLogger`` ``metrics.csv``.

Uses matplotlib's object-oriented API with the Agg canvas, so it never opens a window and never
changes the global pyplot backend.
"""

from __future__ import annotations

import csv
import math
import os
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_learning_curves", "read_metrics_csv"]


def _float(s: str | None) -> float:
    if s is None or s == "":
        return math.nan
    try:
        return float(s)
    except ValueError:
        return math.nan


def read_metrics_csv(csv_path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a metrics CSV into ``{column: float array}`` (empty cells become NaN).

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: the file has no header or no data rows.
    """
    csv_path = Path(csv_path)
    if not csv_path.is_file():
        raise FileNotFoundError(f"metrics CSV not found: {csv_path}")
    with csv_path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        columns = list(reader.fieldnames or [])
    if not columns or not rows:
        raise ValueError(f"metrics CSV {csv_path} is empty (no header or no data rows)")
    return {c: np.array([_float(r.get(c)) for r in rows], dtype=np.float64) for c in columns}


def _fill_x_by_step(data: dict[str, np.ndarray], x: np.ndarray) -> np.ndarray:
    """Fill missing x values from another row with the same step.

    A metric logged in its own ``log`` call (e.g. evaluation) shares the step, but not the
    ``frames``/``wall_clock_s`` columns, of the training row of that step.
    """
    step = data.get("step")
    if step is None or not np.isnan(x).any():
        return x
    known = ~np.isnan(x) & ~np.isnan(step)
    lookup = dict(zip(step[known].tolist(), x[known].tolist(), strict=True))
    filled = x.copy()
    for i in np.flatnonzero(np.isnan(x)):
        filled[i] = lookup.get(float(step[i]), math.nan)
    return filled


def plot_learning_curves(
    csv_path: str | os.PathLike,
    out_png: str | os.PathLike,
    y_keys: Sequence[str] = ("train/episode_return", "reward_terms/tracking_xy"),
    x_keys: Sequence[str] = ("frames", "wall_clock_s"),
    title: str | None = None,
) -> Path:
    """Plot each of ``y_keys`` (rows) against each of ``x_keys`` (columns) into ``out_png``.

    Keys absent from the CSV are skipped with a warning. Returns the path of the PNG.

    Raises:
        FileNotFoundError: ``csv_path`` does not exist.
        ValueError: the CSV has no data rows, or none of ``y_keys`` or none of ``x_keys`` is a
            column of it.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if isinstance(y_keys, str):
        y_keys = (y_keys,)
    if isinstance(x_keys, str):
        x_keys = (x_keys,)
    data = read_metrics_csv(csv_path)
    available = ", ".join(data)

    def present(keys: Sequence[str], kind: str) -> list[str]:
        found = [k for k in keys if k in data]
        missing = [k for k in keys if k not in data]
        if not found:
            raise ValueError(
                f"none of the {kind} keys {list(keys)} is a column of {csv_path}; "
                f"columns: {available}"
            )
        if missing:
            warnings.warn(f"skipping {kind} keys not in {csv_path}: {missing}", stacklevel=3)
        return found

    ys = present(y_keys, "y")
    xs = present(x_keys, "x")
    x_data = {x: _fill_x_by_step(data, data[x]) for x in xs}

    fig = Figure(figsize=(4.5 * len(xs), 3.0 * len(ys)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(ys), len(xs), squeeze=False, sharex="col")
    for i, y_key in enumerate(ys):
        y = data[y_key]
        for j, x_key in enumerate(xs):
            ax = axes[i][j]
            x = x_data[x_key]
            ok = np.isfinite(x) & np.isfinite(y)
            if ok.any():
                order = np.argsort(x[ok], kind="stable")
                ax.plot(x[ok][order], y[ok][order], lw=1.2)
            else:
                ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
            ax.grid(True, alpha=0.3)
            if i == len(ys) - 1:
                ax.set_xlabel(x_key)
            if j == 0:
                ax.set_ylabel(y_key)
    if title:
        fig.suptitle(title)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=100)
    return out_png
