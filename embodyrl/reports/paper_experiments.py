"""The paper's experiments on docs/results.md, beside the paper's numbers.

Reads ``artifacts/paper_eval/<experiment>/results.json`` (written by ``recipes/evaluate.py
experiment=<experiment>``, then copied there) and ``artifacts/paper_eval/paper.json`` (the
paper's own numbers, each with the place in the paper it comes from). Every line is computed
from those files; an experiment whose folder is missing is said to be missing.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.eval.convergence import mean_trace_settling
from embodyrl.eval.metrics import rate_text, wilson_interval
from embodyrl.eval.paired import BELOW, paired_against
from embodyrl.eval.paper.config import LABELS
from embodyrl.reports.tables import markdown_table, number, survival_cell

EXPERIMENTS = ("hardware", "abrupt", "sweeps", "gaits")
#: The paper's convergence claim and the targets this project set from it (median, p90).
SETTLE_TARGETS_S = (0.4, 1.0)


def _rate_cell(rate: float, trials: int | None) -> str:
    """``0.95 [0.87, 0.98] (n=64)``: a share of trials with its Wilson interval."""
    if not trials:
        return _num(rate)
    return rate_text(rate, *wilson_interval(round(rate * trials), trials), trials)


def _num(v: Any, fmt: str = ".2f") -> str:
    return number(v, fmt, infinite="never")  # an infinite time: never settled


def _measured(row: Mapping[str, Any] | None) -> bool:
    return bool(row) and "return" in row


def _ret(r: Mapping[str, Any]) -> str:
    return f"{r['return']:.1f} [{r['return_ci_low']:.1f}, {r['return_ci_high']:.1f}]"


def _short(commit: str) -> str:
    """12 hex digits, keeping a ``-dirty`` mark (a tree with uncommitted changes)."""
    return commit[:12] + ("-dirty" if commit.endswith("-dirty") else "")


def _protocol(tables: Mapping[str, Any]) -> str:
    p = tables.get("protocol", {})
    cfg = p.get("config", {})
    trials = cfg.get("trials", "?")
    ran = sorted({_short(r["commit"]) for rows in tables.get("results", {}).values()
                  for r in rows.values() if r.get("commit")})  # fmt: skip
    pairs = f" (its pairs ran at {', '.join(f'`{c}`' for c in ran)})" if ran else ""
    return (
        f"`{p.get('command', 'python recipes/evaluate.py experiment=' + p.get('experiment', '?'))}`"
        f" at commit `{_short(str(p.get('commit', '?')))}`{pairs}, {trials} "
        f"{'trial' if trials == 1 else 'trials'} per (condition, "
        f"model), seed {cfg.get('seed', 2027)}; every model on the same trials."
    )


def hardware_lines(tables: Mapping[str, Any], paper: Mapping[str, Any]) -> list[str]:
    """Ours (normalised, raw in brackets) beside the paper's normalised values."""
    results, norm = tables["results"], tables.get("normalised", {})
    ref = paper.get("hardware", {})
    rows = []
    for cond, by_model in norm.items():
        for m, n in by_model.items():
            r, p = results[cond][m], ref.get("rows", {}).get(cond, {}).get(m)
            ours = [
                f"{n['survival']:.3f} ({r['survival']:.2f} [{r['survival_ci_low']:.2f}, "
                f"{r['survival_ci_high']:.2f}])",
                f"{n['time_alive_s']:.3f} ({r['time_alive_s']:.1f} s)",
                f"{n['distance_m']:.3f} ({r['distance_m']:.2f} m)",
                f"{n['heading']:.3f} ({math.degrees(r['heading_deviation_rad']):.1f} deg)",
            ]
            theirs = " / ".join(f"{v:.3f}" for v in p) if p else "-"
            rows.append([cond, LABELS[m], *ours, theirs])
    head = ["condition", "method", "success [95% CI]", "TTF", "distance", "deviation",
            "paper (success / TTF / distance / deviation)"]  # fmt: skip
    rows_measured = (r for by in results.values() for r in by.values() if _measured(r))
    trials = next((r["trials"] for r in rows_measured), "-")
    note = (
        f"Simulation, {trials} trials per row, normalised as the paper does (over the best row "
        "of each column; "
        f"heading as its cosine). The paper: {ref.get('source', 'Table q3_static')}, "
        f"{ref.get('trials', 10)} real trials per row; its 1.0 is {ref.get('scale', '-')}."
    )
    return [note, "", *markdown_table(head, rows), "", *paired_lines(results)]


def abrupt_lines(tables: Mapping[str, Any], paper: Mapping[str, Any]) -> list[str]:
    """After the change: survival, return, and the estimate's settling time (adapters)."""
    rows = []
    for cond, by_model in tables["results"].items():
        for m, r in by_model.items():
            if not _measured(r) or "after_change" not in r:
                continue
            after, conv = r["after_change"], r.get("convergence") or {}
            settle = (
                f"{_num(conv.get('median_s'))} / {_num(conv.get('p90_s'))} "
                f"({conv.get('never_settled')} of {conv.get('envs')} never)"
                if conv
                else "-"
            )
            mean = (
                _num(mean_trace_settling(conv["estimate_mean"], conv["truth_mean"], conv["dt"]))
                if conv
                else "-"
            )
            alive = _rate_cell(r["alive_at_change"], after.get("trials"))
            rows.append([cond, LABELS[m], alive, survival_cell(after),
                         _ret(after), conv.get("quantity", "-"), settle, mean,
                         _settling_verdict(conv)])  # fmt: skip
    med, p90 = SETTLE_TARGETS_S
    head = ["condition", "model", "alive at change", "survival after", "return after [95% CI]",
            "estimate of", "settles in s: median / p90", "mean estimate settles in s",
            "settling target"]  # fmt: skip
    note = (
        "Settled: the estimate enters and stays within 20 % of the change until the episode "
        "ends; an env that never does counts as infinite. The mean-estimate column applies the "
        "same rule to the estimate averaged over the trials, as the paper's figure plots it: "
        "kinder, since per-env noise averages out, and not a target. "
        f"The paper: {paper.get('abrupt', {}).get('claim', 'converges within 0.4 s')}. "
        f"Targets here (the settling target column): median <= {med} s and p90 <= {p90} s."
    )
    return [note, "", *markdown_table(head, rows), "", *paired_lines(tables["results"])]


def _settling_verdict(conv: Mapping[str, Any]) -> str:
    """``met`` or ``**missed**`` against :data:`SETTLE_TARGETS_S` (``-``: no estimate)."""
    if not conv.get("envs"):
        return "-"
    med, p90 = SETTLE_TARGETS_S
    ok = (conv["median_s"] or math.inf) <= med and (conv["p90_s"] or math.inf) <= p90
    return "met" if ok else "**missed**"


def sweeps_lines(tables: Mapping[str, Any], paper: Mapping[str, Any]) -> list[str]:
    """S_rel at the points where the Oracle is above No Adaptation beyond noise, the other
    points named, the means, and paired verdicts."""
    results, srel = tables["results"], tables.get("s_rel", {})
    models = sorted({m for by in srel.values() for m in by})
    head = ["point", "No Adaptation", "Oracle", *(f"S_rel {LABELS[m]}" for m in models)]
    rows, quiet = [], []
    for cond, by_model in results.items():
        na, oracle = by_model.get("no_adaptation"), by_model.get("oracle")
        if not (_measured(na) and _measured(oracle)):
            continue
        if not any((srel.get(cond, {}).get(m) or {}).get("s_rel") is not None for m in models):
            quiet.append(cond)
            continue
        cells = []
        for m in models:
            point = srel.get(cond, {}).get(m)
            cells.append(
                "-" if point is None else
                f"{point['s_rel']:.2f}" if point["s_rel"] is not None else point["status"]
            )  # fmt: skip
        rows.append([cond, _ret(na), _ret(oracle), *cells])
    rest = (
        f"No gap beyond noise between the Oracle and No Adaptation (or the Oracle below) at the "
        f"other {len(quiet)} of {len(rows) + len(quiet)} points: {', '.join(quiet)}. Every "
        "point's returns: `artifacts/paper_eval/sweeps/table.csv`."
    )
    claim = paper.get("sweeps", {}).get("claim")
    said = [f"The paper: {claim}.", ""] if claim else []
    means = _mean_lines(tables.get("s_rel_means", {}))
    return [*said, *markdown_table(head, rows), "", rest, "", *means, *paired_lines(results)]


def _mean_lines(by_axis: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """Per sweep axis and model: mean S_rel capped at 1 / uncapped, over the points with a gap."""
    models = list(dict.fromkeys(m for by_model in by_axis.values() for m in by_model))
    if not models:
        return []
    rows = []
    for axis, by_model in by_axis.items():
        cells = []
        for m in models:
            s = by_model.get(m)
            cells.append(
                "-" if s is None else
                f"no point with a gap ({s['points']} points)" if s["capped"] is None else
                f"{s['capped']:.2f} / {s['uncapped']:.2f} ({s['points_with_gap']} of {s['points']})"
            )  # fmt: skip
        rows.append([axis, *cells])
    head = [
        "axis",
        *(f"{LABELS[m]}: mean S_rel capped / uncapped (points with a gap)" for m in models),
    ]
    return [*markdown_table(head, rows), ""]


def paired_lines(results: Mapping[str, Any]) -> list[str]:
    """Where each model is below No Adaptation in episode return, paired on the same trials
    and corrected over the experiment's points (none where no per-trial returns were kept)."""
    lines = []
    for m in ("explicit", "latent", "implicit"):
        points = paired_against(results, m)
        if points:
            below = [c for c, p in points.items() if p["verdict"] == BELOW]
            lines.append(
                f"- {LABELS[m]} below No Adaptation (paired, 95 % over all {len(points)} points): "
                + (", ".join(below) if below else "at no point")
            )
    return lines


def gaits_lines(tables: Mapping[str, Any], paper: Mapping[str, Any]) -> list[str]:
    """What the foot-contact figure shows, and the paper's figure it stands beside."""
    results = tables["results"]
    models = {m: None for by_model in results.values() for m in by_model}
    return [
        f"Which feet touch the ground over each trial: {' and '.join(LABELS[m] for m in models)} "
        f"on {', '.join(f'`{c}`' for c in results)}, the same trial for every model. The paper: "
        "Fig. q3_static_gait (FR 0.3 and +5 kg, Explicit against No Adaptation, where the "
        "baseline fails). A picture of the gait, not a rate: one trial per pair."
    ]


#: The command that trains each model an experiment may list (the models it loads by name).
TRAIN_COMMANDS = {
    "implicit": "python recipes/ppo_urma.py pipeline=implicit",
    "explicit": "python recipes/adapter_sl.py pipeline=adapter_explicit",
    "latent": "python recipes/adapter_sl.py pipeline=adapter_latent",
}


def untrained_lines(results: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """One line naming the models the experiment lists but could not run (not trained),
    with the command that trains each and how its pairs are then added."""
    models = {m for by in results.values() for m in by}
    absent = [m for m in sorted(models) if not any(_measured(by.get(m)) for by in results.values())]
    if not absent:
        return []
    named = ", ".join(
        LABELS[m] + (f" (`{TRAIN_COMMANDS[m]}`)" if m in TRAIN_COMMANDS else "") for m in absent
    )
    return [
        f"Not in this experiment's tables (not trained when it ran): {named}. Once trained, "
        "`seed_from=` runs its pairs alone, on these trials (docs/evaluation.md)."
    ]


def paper_experiment_lines(folder: str | Path) -> list[str]:
    """The sections of docs/results.md for the paper's experiments (``##`` headings)."""
    folder = Path(folder)
    paper_path = folder / "paper.json"
    paper = json.loads(paper_path.read_text()) if paper_path.is_file() else {}
    render = {"hardware": hardware_lines, "abrupt": abrupt_lines, "sweeps": sweeps_lines,
              "gaits": gaits_lines}  # fmt: skip
    titles = {
        "hardware": "The paper's hardware table, replayed in simulation",
        "abrupt": "Abrupt changes at t = 5 s: identification and recovery",
        "sweeps": "Sweeps of the joint-limit scale and the trunk mass (S_rel)",
        "gaits": "Foot-contact timelines",
    }
    lines: list[str] = []
    for name in EXPERIMENTS:
        path = folder / name / "results.json"
        lines += [f"## {titles[name]}", ""]
        if not path.is_file():
            lines += [f"Not yet run at full size (`python recipes/evaluate.py experiment={name}`)."]
            lines.append("")
            continue
        tables = json.loads(path.read_text())
        lines += [_protocol(tables), "", *render[name](tables, paper)]
        untrained = untrained_lines(tables["results"])
        lines += ["", *untrained] if untrained else []
        for png in sorted((folder / name).glob("*.png")):
            lines += ["", f"![{name}](../artifacts/paper_eval/{name}/{png.name})"]
        lines.append("")
    return lines


__all__ = ["EXPERIMENTS", "SETTLE_TARGETS_S", "paper_experiment_lines"]
