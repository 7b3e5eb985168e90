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
    "AXES",
    "EVAL_PANELS",
    "axis_style",
    "eval_conditions",
    "figure_grid",
    "plot_eval_curves",
    "plot_learning_curves",
    "read_metrics_csv",
    "save_figure",
    "style_axis",
]

#: How each metric is drawn: ``(label with unit, fixed y range or None, reference lines)``,
#: a reference line being ``(y, label)``. Matched on the key's last ``/`` part, so
#: ``eval/fr_leg_0.3/survival`` and ``eval/survival`` share one style.
AXES: dict[str, tuple[str, tuple[float, float] | None, tuple[tuple[float, str], ...]]] = {
    "survival": ("survival (fraction of trials)", (0.0, 1.05), ()),
    "termination_rate": ("terminations per step", None, ()),
    "tracking_xy": ("xy tracking reward (0 to 1)", (0.0, 1.05), ()),
    "return": ("episode return", None, ()),
    "episode_return": ("episode return", None, ()),
    "episode_length": ("episode length (steps)", None, ()),
    "distance_m": ("distance (m)", None, ()),
    "progress_speed": ("progress speed (m/s)", None, ()),
    "forward_speed": ("forward speed (m/s)", None, ()),
    "heading_deviation_rad": ("heading deviation (rad)", None, ()),
    "joint_speed_max": ("max joint speed (rad/s)", None, ((15.0, "failure rule: 15 rad/s"),)),
    "max_joint_speed": ("max joint speed (rad/s)", None, ((15.0, "failure rule: 15 rad/s"),)),
    "rmse_all_norm": (
        "RMSE / mean predictor's",
        (0.0, 1.2),
        ((1.0, "mean predictor (1.0)"),),
    ),
    "frames": ("frames (env steps)", None, ()),
    "lineage_frames": ("frames over the lineage (env steps)", None, ()),
    "wall_clock_s": ("wall-clock (s)", None, ()),
    "lineage_wall_clock_s": ("wall-clock over the lineage (s)", None, ()),
    "step": ("iteration", None, ()),
    "lineage_step": ("step over the lineage", None, ()),
    "lr": ("learning rate", None, ()),
}
#: The smallest y span a free axis shows, as a fraction of the data's magnitude (so noise of
#: +-0.005 around 0.9 does not fill the panel and read as a trend) and absolutely.
MIN_SPAN_FRACTION, MIN_SPAN = 0.1, 1e-3


def axis_style(key: str) -> tuple[str, tuple[float, float] | None, tuple[tuple[float, str], ...]]:
    """:data:`AXES`' entry for ``key`` (its last ``/`` part); unknown keys keep their name."""
    return AXES.get(key.split("/")[-1], (key, None, ()))


def style_axis(ax, key: str, values: np.ndarray | None = None) -> None:
    """Label ``ax``'s y axis with ``key``'s unit, fix its range (or widen a free one to the
    minimum span) and draw its reference lines."""
    label, fixed, lines = axis_style(key)
    ax.set_ylabel(label)
    for y, text in lines:
        ax.axhline(y, color="k", ls=":", lw=1.0)
        ax.annotate(text, (0.01, y), xycoords=("axes fraction", "data"), fontsize="x-small",
                    va="bottom")  # fmt: skip
    if fixed is not None:
        ax.set_ylim(*fixed)
        return
    finite = values[np.isfinite(values)] if values is not None else np.array([])
    if finite.size:
        low, high = float(finite.min()), float(finite.max())
        low, high = min([low, *(y for y, _ in lines)]), max([high, *(y for y, _ in lines)])
        span = max(MIN_SPAN, MIN_SPAN_FRACTION * max(abs(low), abs(high)))
        if high - low < span:
            mid = 0.5 * (low + high)
            ax.set_ylim(mid - span / 2, mid + span / 2)


def _mark_stages(ax, x: np.ndarray, stage: np.ndarray | None) -> None:
    """Dashed vertical lines where ``stage`` (a lineage CSV's ``stage_index``) changes."""
    if stage is None:
        return
    ok = np.isfinite(x) & np.isfinite(stage)
    order = np.argsort(x[ok], kind="stable")
    xs, st = x[ok][order], stage[ok][order]
    for i in np.flatnonzero(np.diff(st) != 0):
        ax.axvline(xs[i + 1], color="grey", ls="--", lw=0.8)
        ax.annotate(f"stage {int(st[i + 1])}", (xs[i + 1], 1.0), xycoords=("data", "axes fraction"),
                    fontsize="x-small", rotation=90, va="top", ha="right")  # fmt: skip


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
            style_axis(ax, y_key, y)
            _mark_stages(ax, x_data[x_key], data.get("stage_index"))
            if i == len(ys) - 1:
                ax.set_xlabel(axis_style(x_key)[0])
            if j == 0:
                ax.set_title(y_key, fontsize="small", loc="left")
            else:
                ax.set_ylabel("")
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
    """Plot the periodic evaluation against ``frames`` into ``out_png``: one row per
    condition (the nominal baseline ``eval/<metric>`` first), one panel per
    :data:`EVAL_PANELS` metric the CSV logs, the Oracle solid and No Adaptation dashed; every
    axis with its unit, fixed ranges where a metric has them (survival 0-1) and the failure
    rule's 15 rad/s line on joint speed.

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
    fig, axes = figure_grid(len(conditions), len(metrics), width=3.4, height=2.0)
    for row, (cond, probes) in enumerate(conditions.items()):
        for ax, metric in zip(axes[row], metrics, strict=True):
            shown = []
            for probe, style in (("oracle", "-"), (NO_ADAPTATION, "--")):
                col = probes.get(probe, {}).get(metric)
                if col is not None:
                    label = "Oracle" if probe == "oracle" else "No Adaptation"
                    _plot_xy(ax, x, data[col], color="C0" if probe == "oracle" else "C1",
                             ls=style, lw=1.2, label=label)  # fmt: skip
                    shown.append(data[col])
            style_axis(ax, metric, np.concatenate(shown) if shown else None)
            ax.grid(True, alpha=0.3)
            if row == 0:
                ax.set_title(axis_style(metric)[0], fontsize="small")
            ax.set_ylabel(cond if ax is axes[row][0] else "", fontsize="small")
            if row == len(conditions) - 1:
                ax.set_xlabel("frames (env steps)")
    handles, labels = axes[0][0].get_legend_handles_labels()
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
