"""Learning-curve and per-condition evaluation plots from a ``RunLogger`` ``metrics.csv``.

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

__all__ = [
    "EVAL_PANELS",
    "eval_conditions",
    "figure_grid",
    "plot_eval_curves",
    "plot_learning_curves",
    "read_metrics_csv",
    "save_figure",
]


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

    fig, axes = figure_grid(len(ys), len(xs))
    for i, y_key in enumerate(ys):
        y = data[y_key]
        for j, x_key in enumerate(xs):
            ax = axes[i][j]
            if not _plot_xy(ax, x_data[x_key], y, lw=1.2):
                ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
            ax.grid(True, alpha=0.3)
            if i == len(ys) - 1:
                ax.set_xlabel(x_key)
            if j == 0:
                ax.set_ylabel(y_key)
    return save_figure(fig, out_png, title)


#: The panels of :func:`plot_eval_curves`: the first metric of each tuple that the CSV logs
#: (the later names are those of older runs' periodic evaluation).
EVAL_PANELS: tuple[tuple[str, ...], ...] = (
    ("survival",),
    ("return",),
    ("distance_m", "progress_speed", "forward_speed"),
    ("joint_speed_max", "max_joint_speed", "overspeed"),
)
# As embodyrl.eval.periodic names them (not imported: it pulls in the envs; a test checks):
NO_ADAPTATION = "no_adaptation"  # PROBE_SEGMENTS[NOMINAL], the No Adaptation probe's segment
BASELINE = "nominal"  # BASELINE, the condition logged without a prefix (eval/<metric>)


def eval_conditions(columns: Sequence[str]) -> dict[str, dict[str, dict[str, str]]]:
    """``{condition: {"oracle" | "no_adaptation": {metric: column}}}`` from the periodic
    evaluation's columns: ``eval/<metric>`` (the nominal baseline), ``eval/<condition>/<metric>``
    and their ``no_adaptation/`` variants. Conditions in column order, the baseline first."""
    found: dict[str, dict[str, dict[str, str]]] = {BASELINE: {}}
    for col in columns:
        parts = col.split("/")
        if parts[0] != "eval" or len(parts) < 2:
            continue
        parts = parts[1:]
        cond = BASELINE if len(parts) == 1 or parts[0] == NO_ADAPTATION else parts.pop(0)
        probe = parts.pop(0) if len(parts) == 2 and parts[0] == NO_ADAPTATION else "oracle"
        if len(parts) == 1:
            found.setdefault(cond, {}).setdefault(probe, {})[parts[0]] = col
    return {c: probes for c, probes in found.items() if probes}


def plot_eval_curves(
    csv_path: str | os.PathLike, out_png: str | os.PathLike, title: str | None = None
) -> Path | None:
    """Plot the periodic evaluation per condition against ``frames`` into ``out_png``: one
    panel per :data:`EVAL_PANELS` metric the CSV logs, one line per condition (the nominal
    baseline ``eval/<metric>`` included), the No Adaptation probe dashed in the same colour.

    Returns the PNG's path, or None (nothing written) when the CSV has no
    ``eval/<condition>/`` columns.

    Raises:
        FileNotFoundError: ``csv_path`` does not exist.
        ValueError: the CSV has no data rows.
    """
    data = read_metrics_csv(csv_path)
    conditions = eval_conditions(list(data))
    if set(conditions) <= {BASELINE} or "frames" not in data:
        return None
    logged = {m for probes in conditions.values() for cols in probes.values() for m in cols}
    metrics = [
        next(m for m in panel if m in logged) for panel in EVAL_PANELS if logged & set(panel)
    ]
    x = _fill_x_by_step(data, data["frames"])
    fig, axes = figure_grid(1, len(metrics), width=4.0, height=3.2)
    for ax, metric in zip(axes[0], metrics, strict=True):
        for i, (cond, probes) in enumerate(conditions.items()):
            for probe, style in (("oracle", "-"), (NO_ADAPTATION, "--")):
                col = probes.get(probe, {}).get(metric)
                label = cond if probe == "oracle" else None
                if col is not None:
                    _plot_xy(ax, x, data[col], color=f"C{i % 10}", ls=style, lw=1.2, label=label)
        ax.set_title(metric)
        ax.set_xlabel("frames")
        ax.grid(True, alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    if any(NO_ADAPTATION in p for p in conditions.values()):
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="grey", ls="--"))
        labels.append("dashed: No Adaptation")
    fig.legend(handles, labels, loc="outside right upper", fontsize="small")
    return save_figure(fig, out_png, title)


def figure_grid(rows: int, cols: int, width: float = 4.5, height: float = 3.0):
    """A constrained-layout figure on the Agg canvas and its ``rows x cols`` axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width * cols, height * rows), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, squeeze=False, sharex="col")


def _plot_xy(ax, x: np.ndarray, y: np.ndarray, **style) -> bool:
    """Plot the finite points of ``(x, y)`` in x order; False when there are none."""
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.any():
        order = np.argsort(x[ok], kind="stable")
        ax.plot(x[ok][order], y[ok][order], **style)
    return bool(ok.any())


def save_figure(fig, out_png: str | os.PathLike, title: str | None) -> Path:
    """Save ``fig`` (titled ``title`` when given) as a 100-dpi PNG, creating its folder."""
    if title:
        fig.suptitle(title)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=100)
    return out_png
