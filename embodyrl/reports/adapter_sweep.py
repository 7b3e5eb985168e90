"""Markdown table and PNG of an adapter sweep file (``encoders.json``, ``windows.json``), as
:func:`embodyrl.training.adapter_sweep.run_sweep` writes it."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.data.body_errors import CLASSES, REACHING_SCALE
from embodyrl.reports.tables import markdown_table, number

__all__ = [
    "PAPER_TABLE_I",
    "body_columns",
    "body_lines",
    "plot_sweep",
    "ranking_line",
    "same_protocol",
    "sweep_lines",
]

#: The paper's Table I: validation RMSE of the explicit adapter per temporal encoder.
PAPER_TABLE_I = {"mlp": 2.53e-2, "gru": 2.28e-2, "lstm": 2.02e-2, "transformer": 2.39e-2}
GROUPS = ("nominal", "torque_limit", "range_min", "range_max", "trunk_mass")
OURS = (
    "Ours: RMSE on the validation split of normalised targets (each (joint, channel) "
    "standardised by the training set's mean and std; `all` = over every normalised channel "
    "of the 12 joints' nominal position, torque limit, range min and max and the trunk mass); "
    "description units in the json (nominal and range / pi rad, torque limit / 50 N m, "
    "trunk-mass offset / 5 kg)."
)
PAPER_NOTE = (
    "The paper does not state its units or normalisation, and its data and budget are far "
    "larger: compare the ranking, not the values."
)


def _is_encoders(data: Mapping) -> bool:
    return data.get("sweep") == "encoders"


def body_columns(errors: Mapping[str, Any] | None) -> dict[str, float | None]:
    """The restricted leg's width RMSE and bias on bodies whose restriction reaches the gait
    and on those where it cannot, and the trunk-mass RMSE (kg), from a variant's
    ``body_errors`` (None where it has none)."""
    by_class = (errors or {}).get("by_class", {})
    out = {}
    for klass in CLASSES[:2]:  # reaching, unreached (intact bodies have no restriction)
        width = by_class.get(klass, {}).get("width", {})
        out[f"width_rmse_{klass}"] = width.get("rmse")
        out[f"width_bias_{klass}"] = width.get("bias")
    masses = [c["mass"] for c in by_class.values()]
    total = sum(m["windows"] for m in masses)
    pooled = (sum(m["rmse"] ** 2 * m["windows"] for m in masses) / total) ** 0.5 if total else None
    out["mass_rmse_kg"] = pooled
    return out


#: Protocol entries that make two sweeps comparable: same data, policy, seed and budget.
SHARED = ("dataset", "dataset_card_sha256", "base_policy", "seed", "budget")


def same_protocol(data: Mapping, other: Mapping | None) -> bool:
    """Whether sweep ``data`` ran on ``other``'s data, base policy, seed and budget."""
    if other is None:
        return False
    mine, theirs = data["protocol"], other["protocol"]
    return all(mine.get(k) == theirs.get(k) for k in SHARED)


def sweep_lines(data: dict, after: dict | None = None) -> list[str]:
    """The sweep as markdown lines: the table, the protocol and what the numbers are; printed
    below sweep ``after`` with the same protocol, it says so instead of repeating it."""
    variants = data["variants"]
    groups = [g for g in GROUPS if any(f"{g}_norm" in e["val_rmse"] for e in variants.values())]
    paper = _is_encoders(data)
    head = ["variant", "encoder", "T", "val RMSE (all, norm.)"]
    head += ["paper Table I"] if paper else []
    head += [f"{g} (norm.)" for g in groups] + ["steps", "minutes", "params", "stopped by"]
    rows = []
    for name, e in variants.items():
        rmse, enc = e["val_rmse"], e["adapter"]["encoder"]
        row = [name, enc, str(e["adapter"]["window"]), number(rmse.get("all_norm"), ".2e", "-")]
        row += [number(PAPER_TABLE_I.get(enc), ".2e")] if paper else []
        row += [number(rmse.get(f"{g}_norm"), ".2e", "-") for g in groups]
        row += [str(e["steps"]), f"{e['wall_clock_s'] / 60:.2f}", f"{e['params']:,}", e["stopped"]]
        rows.append(row)
    lines = markdown_table(head, rows)
    if same_protocol(data, after):
        lines += ["", f"Protocol, units and body classes as in the {after['sweep']} table above "
                  "(the same data, base policy, seed and budget)."]  # fmt: skip
        return lines + body_lines(variants, intro=False)
    p = data["protocol"]
    counts, budget = p["dataset_counts"], p["budget"]
    lines += [
        "",
        f"Same data, seed and budget for every variant: dataset `{p['dataset']}` (card sha256 "
        f"{p['dataset_card_sha256'][:12]}; {counts['train']['trajectories']} train / "
        f"{counts['val']['trajectories']} val trajectories), base policy sha256 "
        f"{p['base_policy']['sha256'][:12]}, seed {p['seed']}, budget max_steps="
        f"{budget['max_steps']}, max_minutes={budget['max_minutes']} (binding: "
        f"{', '.join(data.get('binding', []))}; a time budget favours fast encoders, see steps), "
        f"commit {p['commit']}.",
        "",
        OURS + (" " + PAPER_NOTE if paper else ""),
    ]
    if paper:
        lines += ["", ranking_line(variants)]
    return lines + body_lines(variants)


def ranking_line(variants: Mapping[str, Any]) -> str:
    """Our encoders best first beside the paper's Table I order, and whether they agree."""
    ours = sorted(variants, key=lambda n: variants[n]["val_rmse"]["all_norm"])
    encs = [variants[n]["adapter"]["encoder"] for n in ours]
    theirs = sorted((e for e in encs if e in PAPER_TABLE_I), key=PAPER_TABLE_I.get)
    same = [e for e in encs if e in PAPER_TABLE_I] == theirs
    return (f"Ranking, best first: ours {', '.join(encs)}; the paper's {', '.join(theirs)} "
            f"({'the same order' if same else 'a different order'}).")  # fmt: skip


def body_lines(variants: Mapping[str, Any], intro: bool = True) -> list[str]:
    """The restricted leg's width error where the restriction reaches the gait and where it
    cannot, and the trunk-mass error, per variant with ``body_errors`` (none: no lines);
    ``intro``: with the paragraph that says what the columns are."""
    rows = []
    for name, e in variants.items():
        if e.get("body_errors"):
            c = body_columns(e["body_errors"])
            widths = [
                number(c[f"width_{s}_{k}"], ".3f", "-")
                for k in CLASSES[:2]
                for s in ("rmse", "bias")
            ]
            rows.append([name, *widths, number(c["mass_rmse_kg"], ".3f", "-")])
    if not rows:
        return []
    head = ["variant", "width RMSE, reaching", "width bias, reaching", "width RMSE, unreached",
            "width bias, unreached", "trunk mass RMSE (kg)"]  # fmt: skip
    explained = [
        "",
        "Errors by body, on the validation split: the restricted leg's joint-range width "
        "(estimate - truth, range / pi rad, the mean over its three joints) on bodies whose "
        f"restriction reaches the gait (scale <= {REACHING_SCALE}: the identifiability probe "
        "tells them from the intact robot) and on those where it cannot (scale above it and "
        "below 1: the gait never meets the limit, so no estimator sees it), and the trunk-mass "
        "offset's RMSE over every body.",
    ]
    return [*(explained if intro else []), "", *markdown_table(head, rows)]


def plot_sweep(data: dict, path: str | os.PathLike) -> Path:
    """A PNG of the sweep: bars per encoder (ours beside the paper's Table I) for
    ``encoders``, overall and per-group validation RMSE against T for any other sweep."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    variants = data["variants"]
    fig = Figure(figsize=(9.0, 3.2), layout="constrained")
    FigureCanvasAgg(fig)
    if _is_encoders(data):
        names = list(variants)
        encs = [variants[n]["adapter"]["encoder"] for n in names]
        ours, theirs = fig.subplots(1, 2)
        ours.bar(names, [variants[n]["val_rmse"]["all_norm"] for n in names], color="C0")
        ours.set_title("ours: val RMSE (normalised targets)", fontsize=9)
        theirs.bar(names, [PAPER_TABLE_I.get(e, math.nan) for e in encs], color="C1")
        theirs.set_title("paper Table I (units not stated)", fontsize=9)
        for ax in (ours, theirs):
            ax.set_ylabel("RMSE")
            ax.grid(True, axis="y", alpha=0.3)
    else:
        ax = fig.subplots()
        order = sorted(variants, key=lambda n: variants[n]["adapter"]["window"])
        t = [variants[n]["adapter"]["window"] for n in order]
        rmse = [variants[n]["val_rmse"] for n in order]
        ax.plot(t, [r["all_norm"] for r in rmse], "o-", lw=2, color="k", label="all")
        for g in GROUPS:
            if all(f"{g}_norm" in r for r in rmse):
                ax.plot(t, [r[f"{g}_norm"] for r in rmse], ".--", lw=1, label=g)
        ax.set_xscale("log")
        ax.set_xticks(t, [str(x) for x in t])
        ax.set_xlabel("window length T (steps at 50 Hz)")
        ax.set_ylabel("val RMSE (normalised)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"adapter sweep: {data['sweep']}", fontsize=10)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    return out
