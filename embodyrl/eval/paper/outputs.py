"""An experiment's tables (JSON, CSV) and plots (PNG) from its results.

``results`` is ``{condition: {model: result}}`` (:func:`~embodyrl.eval.paper.run.
run_experiment`). S_rel uses the Oracle of decision 1 (``oracle``: the truth in the adapter's
columns) and No Adaptation, per point; the hardware table adds the paper's normalisation:
success, time to failure and distance over the best row of the column, heading deviation as
its cosine.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from embodyrl.eval.metrics import rate_text
from embodyrl.eval.paper.config import LABELS, ExperimentConfig
from embodyrl.eval.paper.resume import TRIALS, trial_config
from embodyrl.eval.paper.run import sweep_point
from embodyrl.eval.plots import figure_grid, save_figure
from embodyrl.eval.srel import srel_means, srel_point
from embodyrl.robots.go2 import LEG_NAMES

COLUMNS = (
    "trials", "survival", "survival_ci_low", "survival_ci_high", "return", "return_ci_low",
    "return_ci_high", "time_alive_s", "distance_m", "heading_deviation_rad",
)  # fmt: skip
NORMALISED = ("survival", "time_alive_s", "distance_m")


def _measured(row: Mapping[str, Any] | None) -> bool:
    return row is not None and "return" in row


def srel_table(results: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """``{condition: {model: srel_point}}`` for every model beside Oracle and No Adaptation."""
    out = {}
    for cond, rows in results.items():
        oracle, na = rows.get("oracle"), rows.get("no_adaptation")
        if not (_measured(oracle) and _measured(na)):
            continue
        out[cond] = {
            m: srel_point(r, oracle, na)
            for m, r in rows.items()
            if m not in ("oracle", "no_adaptation") and _measured(r)
        }
    return out


def hardware_normalised(results: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """The paper's normalisation of the hardware table (see the module docstring)."""
    rows = [r for by_model in results.values() for r in by_model.values() if _measured(r)]
    best = {k: max((r[k] for r in rows), default=0.0) for k in NORMALISED}
    out: dict[str, dict[str, Any]] = {}
    for cond, by_model in results.items():
        for m, r in by_model.items():
            if _measured(r):
                norm = {k: r[k] / best[k] if best[k] > 0 else None for k in NORMALISED}
                norm["heading"] = math.cos(r["heading_deviation_rad"])
                out.setdefault(cond, {})[m] = norm
    return out


def _success(r: Mapping[str, Any]) -> str:
    """``1.00 [0.96, 1.00] (n=100)``: the success rate, its 95 % interval and trial count."""
    return rate_text(r["survival"], r["survival_ci_low"], r["survival_ci_high"], r["trials"])


def hardware_markdown(results: Mapping[str, Mapping[str, Any]]) -> str:
    """The paper's hardware table layout: normalised values, raw ones in brackets (success
    with its 95 % interval and trial count)."""
    norm = hardware_normalised(results)
    lines = [
        "| Condition | Method | Success (norm.) | TTF (norm.) | Distance (norm.) "
        "| Deviation (norm.) |",
        "|---|---|---|---|---|---|",
    ]
    for cond, by_model in norm.items():
        for m, n in by_model.items():
            r = results[cond][m]
            cells = [
                f"{n['survival']:.3f} ({_success(r)})",
                f"{n['time_alive_s']:.3f} ({r['time_alive_s']:.1f} s)",
                f"{n['distance_m']:.3f} ({r['distance_m']:.2f} m)",
                f"{n['heading']:.3f} ({math.degrees(r['heading_deviation_rad']):.1f} deg)",
            ]
            lines.append(f"| {cond} | {LABELS[m]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def flat_rows(results: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One CSV row per (condition, model)."""
    srel = srel_table(results)
    rows = []
    for cond, by_model in results.items():
        for m, r in by_model.items():
            row: dict[str, Any] = {"condition": cond, "model": LABELS[m]}
            if not _measured(r):
                rows.append({**row, "status": r.get("status", "missing")})
                continue
            row.update({k: r.get(k) for k in COLUMNS})
            point = srel.get(cond, {}).get(m)
            row["s_rel"], row["gap"] = (point["s_rel"], point["status"]) if point else (None, None)
            after = r.get("after_change")
            if after:
                row["alive_at_change"] = r["alive_at_change"]
                row["after_change_survival"] = after["survival"]
                row["after_change_return"] = after["return"]
            conv = r.get("convergence")
            if conv:
                for k in ("quantity", "median_s", "p90_s", "never_settled", "envs"):
                    row[f"convergence_{k}"] = conv[k]
            rows.append(row)
    return rows


def write_tables(out_dir: Path, results: Mapping, cfg: ExperimentConfig, protocol: dict) -> dict:
    """``results.json`` (everything, with S_rel and its means) and ``table.csv``."""
    tables: dict[str, Any] = {"protocol": protocol, TRIALS: trial_config(cfg), "results": results}
    srel = srel_table(results)
    tables["s_rel"] = srel
    models = sorted({m for by in srel.values() for m in by})
    groups = {axis: [sweep_point(axis, v) for v in vs] for axis, vs in cfg.sweeps.items()}
    groups = groups or {"all": list(srel)}
    tables["s_rel_means"] = {
        axis: {m: srel_means([srel[c][m] for c in conds if m in srel.get(c, {})]) for m in models}
        for axis, conds in groups.items()
    }
    if cfg.kind == "hardware":
        tables["normalised"] = hardware_normalised(results)
        (out_dir / "hardware.md").write_text(hardware_markdown(results))
    (out_dir / "results.json").write_text(json.dumps(tables, indent=1, allow_nan=True) + "\n")
    rows = flat_rows(results)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with open(out_dir / "table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    return tables


def _models(results: Mapping) -> list[str]:
    return list(dict.fromkeys(m for by in results.values() for m, r in by.items() if _measured(r)))


def plot_sweeps(out_dir: Path, results: Mapping, cfg: ExperimentConfig) -> list[Path]:
    """Return and episode length against each swept value (95 % bands), and S_rel."""
    axes = list(cfg.sweeps)
    srel = srel_table(results)
    fig, ax = figure_grid(3, len(axes), width=4.5, height=3.0)
    for j, axis in enumerate(axes):
        xs = np.array(cfg.sweeps[axis], dtype=float)
        names = [sweep_point(axis, v) for v in cfg.sweeps[axis]]
        for k, m in enumerate(_models(results)):
            style = {"marker": "o", "label": LABELS[m], "color": f"C{k}"}  # one colour a model
            rows = [results[n].get(m) for n in names]
            ok = [_measured(r) for r in rows]
            if not any(ok):
                continue
            x = xs[ok]
            got = [r for r, k in zip(rows, ok, strict=True) if k]
            ret = np.array([r["return"] for r in got])
            lo, hi = (np.array([r[f"return_ci_{s}"] for r in got]) for s in ("low", "high"))
            ax[0, j].plot(x, ret, **style)
            ax[0, j].fill_between(x, lo, hi, alpha=0.2, color=style["color"])
            ax[1, j].plot(x, [r["time_alive_s"] for r in got], **style)
            s = [srel.get(n, {}).get(m, {}).get("s_rel") for n in names]
            if any(v is not None for v in s):
                ax[2, j].plot(xs, [np.nan if v is None else 100 * v for v in s], **style)
        unit = "kg" if axis == "trunk_mass" else "joint-limit scale"
        ax[0, j].set(title=axis, ylabel="episode return")
        ax[1, j].set(ylabel="episode length (s)")
        ax[2, j].set(ylabel="S_rel (%)", xlabel=f"{axis} ({unit})")
        ax[2, j].axhline(100, color="gray", lw=0.5)
        ax[0, j].legend(fontsize=7)
        if ax[2, j].get_lines()[1:]:  # besides the 100 % line: points with a gap
            ax[2, j].legend(fontsize=7)
    return [save_figure(fig, out_dir / "sweeps.png", f"sweeps ({cfg.trials} trials a point)")]


def plot_abrupt(out_dir: Path, results: Mapping, cfg: ExperimentConfig) -> list[Path]:
    """The changed quantity's mean estimate against the truth over time, per condition."""
    conds = [c for c, by in results.items() if any("convergence" in r for r in by.values())]
    if not conds:
        return []
    fig, ax = figure_grid(1, len(conds), width=4.5, height=3.0)
    for j, cond in enumerate(conds):
        for m, r in results[cond].items():
            conv = r.get("convergence")
            if not conv:
                continue
            t = np.arange(len(conv["estimate_mean"])) * conv["dt"]
            ax[0, j].plot(t, conv["estimate_mean"], label=f"{LABELS[m]} estimate")
            ax[0, j].plot(t, conv["truth_mean"], "k--", lw=0.8)
            ax[0, j].set(
                title=cond, xlabel="time (s)", ylabel=f"{conv['quantity']} (description units)"
            )
        ax[0, j].legend(fontsize=7)
    return [
        save_figure(fig, out_dir / "abrupt.png", "estimate (mean over trials) and truth (dashed)")
    ]


def plot_hardware(out_dir: Path, results: Mapping, cfg: ExperimentConfig) -> list[Path]:
    """The normalised hardware metrics per condition, one bar per model."""
    norm = hardware_normalised(results)
    keys = (*NORMALISED, "heading")
    fig, ax = figure_grid(1, len(keys), width=4.0, height=3.0)
    conds = list(norm)
    models = _models(results)
    width = 0.8 / max(len(models), 1)
    for j, k in enumerate(keys):
        for i, m in enumerate(models):
            vals = [norm[c].get(m, {}).get(k) or 0.0 for c in conds]
            ax[0, j].bar(np.arange(len(conds)) + i * width, vals, width, label=LABELS[m])
        ax[0, j].set(title=f"{k} (norm.)", ylim=(0, 1.05))
        ax[0, j].set_xticks(np.arange(len(conds)) + 0.4 - width / 2, conds, rotation=45, fontsize=7)
    ax[0, 0].legend(fontsize=7)
    return [save_figure(fig, out_dir / "hardware.png", "hardware conditions in simulation")]


def plot_gaits(out_dir: Path, results: Mapping, cfg: ExperimentConfig) -> list[Path]:
    """Foot-contact timelines of trial 0 (the paper's gait figure), one panel per pair."""
    pairs = [
        (c, m) for c, by in results.items() for m, r in by.items() if "foot_contact_trial0" in r
    ]
    if not pairs:
        return []
    fig, ax = figure_grid(len(pairs), 1, width=8.0, height=1.3)
    for i, (c, m) in enumerate(pairs):
        contact = np.array(results[c][m]["foot_contact_trial0"])
        ax[i, 0].imshow(
            contact.T,
            aspect="auto",
            cmap="Greys",
            interpolation="nearest",
            extent=(0, len(contact) * 0.02, len(LEG_NAMES) - 0.5, -0.5),
        )
        ax[i, 0].set_yticks(range(len(LEG_NAMES)), LEG_NAMES, fontsize=7)
        ax[i, 0].set_title(f"{c}: {LABELS[m]}", fontsize=8)
    ax[-1, 0].set_xlabel("time (s)")
    return [save_figure(fig, out_dir / "gaits.png", "foot contact (dark: on the ground)")]


PLOTS = {
    "sweeps": plot_sweeps,
    "abrupt": plot_abrupt,
    "hardware": plot_hardware,
    "gaits": plot_gaits,
}


def write_outputs(
    out_dir: str | Path, results: Mapping, cfg: ExperimentConfig, protocol: dict
) -> list[Path]:
    """Tables and the experiment's plots; the paths written."""
    out = Path(out_dir)
    write_tables(out, results, cfg, protocol)
    return [out / "results.json", out / "table.csv", *PLOTS[cfg.kind](out, results, cfg)]


__all__ = [
    "flat_rows",
    "hardware_markdown",
    "hardware_normalised",
    "srel_table",
    "write_outputs",
    "write_tables",
]
