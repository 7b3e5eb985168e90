"""Markdown of an ``adaptation.json`` (:func:`embodyrl.reports.adaptation.combine`): every row
of every condition, the share of the Oracle - No Adaptation gap each adapter closes, and the
targets' verdicts."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from embodyrl.eval.descriptions import ADAPTABLE, NOMINAL, TRUE
from embodyrl.eval.srel import GAP
from embodyrl.reports.adaptation import is_hard, label_of
from embodyrl.reports.tables import markdown_table, survival_cell


def _mean_ci(s: Mapping[str, Any], key: str, fmt: str) -> str:
    """``mean ± 95 % CI half-width`` (the mean alone where the input has no interval)."""
    if s.get(key) is None:
        return "-"
    if f"{key}_ci_low" not in s:
        return format(s[key], fmt)
    return f"{format(s[key], fmt)} ± {format((s[f'{key}_ci_high'] - s[f'{key}_ci_low']) / 2, fmt)}"


def _share_cell(entry: Mapping[str, Any], label: str) -> str:
    share = entry["share_closed"][label]
    if share is not None:
        return f"{share:.2f}"
    return f"{entry['gap']['status']}; R {entry['rows'][label]['return']:.1f}"


def _verdict(passed: bool) -> str:
    return "PASS" if passed else "**FAIL**"


def _rate(v: Mapping[str, Any]) -> dict[str, Any]:
    """A survival target's entry as :func:`survival_cell` reads it."""
    return {**v, "survival": v["value"]}


def _target_lines(label: str, t: Mapping[str, Any]) -> list[str]:
    mean = t["mean_share_closed"]
    if mean["value"] is None:
        mean_text = "no hard condition has a gap beyond noise, S is undefined"
    else:
        mean_text = (
            f"mean S {mean['value']:.2f} with each S capped at 1, {mean['uncapped']:.2f} "
            f"uncapped, over {', '.join(mean['conditions'])}"
        )
    survival = ", ".join(
        f"{c} not evaluated" if v["value"] is None else f"{c} {survival_cell(_rate(v))}"
        for c, v in t["survival"]["conditions"].items()
    )
    below = t["never_below_no_adaptation"]
    below_text = "; ".join(
        f"{v['condition']}: return {v['return']:.1f} (CI high {v['return_ci_high']:.1f}) < "
        f"No Adaptation {v['no_adaptation_return']:.1f} (CI low "
        f"{v['no_adaptation_return_ci_low']:.1f})"
        for v in below["violations"]
    )
    return [
        f"- {label_of(label)}, closes >= {mean['threshold']:.0%} of the gap on the hard "
        f"conditions: {_verdict(mean['passed'])} ({mean_text})",
        f"- {label_of(label)}, survives >= {t['survival']['threshold']:.0%} on "
        f"{' and '.join(t['survival']['conditions'])}: {_verdict(t['survival']['passed'])} "
        f"({survival})",
        f"- {label_of(label)}, never below No Adaptation beyond its interval: "
        f"{_verdict(below['passed'])} ({below_text or 'no condition'})",
    ]


def adaptation_lines(data: Mapping[str, Any], rows: bool = True) -> list[str]:
    """Markdown: every row of every condition (``rows=False``: left out), the share of the gap
    closed per adapter, and the targets' verdicts."""
    adapters, conditions, oracle = data["adapters"], data["conditions"], data.get("oracle", TRUE)
    head = [
        "condition",
        "row",
        "survival [95% CI]",
        "return",
        "distance (m)",
        "commanded (m)",
        "heading dev. (rad)",
    ]
    body = [
        [
            cond,
            label_of(key, oracle),
            survival_cell(s),
            _mean_ci(s, "return", ".1f"),
            _mean_ci(s, "distance_m", ".2f"),
            "-" if s.get("commanded_distance_m") is None else f"{s['commanded_distance_m']:.1f}",
            _mean_ci(s, "heading_deviation_rad", ".2f"),
        ]
        for cond, entry in conditions.items()
        for key, s in entry["rows"].items()
    ]
    gap_head = ["condition", "hard", "Oracle return", "No Adaptation return", "gap"]
    gap_head += [f"{label_of(a)}: share closed" for a in adapters]
    gap_body = [
        [
            cond,
            "yes" if is_hard(cond) else "no",
            _mean_ci(e["rows"][oracle], "return", ".1f"),
            _mean_ci(e["rows"][NOMINAL], "return", ".1f"),
            e["gap"]["status"]
            if e["gap"]["status"] != GAP
            else f"{e['gap']['oracle_return'] - e['gap']['no_adaptation_return']:.1f}",
            *(_share_cell(e, a) for a in adapters),
        ]
        for cond, e in conditions.items()
    ]
    which = (
        "the base policy told the truth in the adapters' columns and the canonical values "
        "elsewhere; Oracle (all), told every true value, is a reference row"
        if oracle == ADAPTABLE
        else "the base policy told every true value"
    )
    detail = [
        "Oracle, the adapters and No Adaptation (the canonical Go2's description) on the same "
        "trials; survival with its 95 % Wilson interval, return, distance along the command "
        "and heading deviation as mean ± 95 % CI half-width.",
        "",
        *markdown_table(head, body),
        "",
    ]
    lines = [
        *(detail if rows else []),
        "### Share of the Oracle - No Adaptation gap in return closed",
        "",
        "S = (R_adapter - R_NA) / (R_Oracle - R_NA), defined where the Oracle's return interval "
        "lies above No Adaptation's; elsewhere (no gap beyond noise, or the Oracle below) the "
        f"adapter's raw return R is shown and the condition is left out of the mean. Oracle: "
        f"{which}.",
        "",
        *markdown_table(gap_head, gap_body),
        "",
        "### Targets",
        "",
    ]
    for a in adapters:
        lines += _target_lines(a, data["targets"][a])
    return lines


__all__ = ["adaptation_lines"]
