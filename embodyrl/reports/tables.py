"""Markdown tables of evaluation results (``eval.json``), rendered by code, never typed.

``results`` is ``{condition: {description: summary}}`` as :func:`embodyrl.eval.conditions.
evaluate_conditions` returns it; an older flat ``{condition: summary}`` is read as the true
description only.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from embodyrl.eval.descriptions import ADAPTABLE, ADAPTIVE, IMPLICIT, LABELS, NOMINAL, TRUE
from embodyrl.eval.estimates import COLUMNS as ESTIMATED_COLUMNS
from embodyrl.eval.metrics import rate_text

Results = Mapping[str, Mapping[str, Mapping[str, Any]]]


def nested(results: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Mapping[str, Any]]]:
    """``{condition: {description: summary}}``, also from the older flat form."""
    out = {}
    for cond, entry in results.items():
        flat = not all(isinstance(v, Mapping) for v in entry.values())
        out[cond] = {TRUE: entry} if flat else dict(entry)
    return out


def markdown_table(head: list[str], rows: Iterable[list[str]]) -> list[str]:
    """The lines of a markdown table: header, rule, one line per row of cells."""
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    return lines + ["| " + " | ".join(cells) + " |" for cells in rows]


def number(value: Any, fmt: str = ".2f", infinite: str = "inf") -> str:
    """``value`` as ``fmt``; ``-`` for None or NaN (undefined), ``infinite`` for +-inf."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return infinite
    return format(value, fmt)


def survival_cell(s: Mapping[str, Any]) -> str:
    """``0.93 [0.86, 0.97] (n=100)``."""
    if "survival" not in s:
        return "-"
    if "survival_ci_low" not in s:
        return number(s["survival"])
    return rate_text(s["survival"], s["survival_ci_low"], s["survival_ci_high"], s["trials"])


def _distance_cell(s: Mapping[str, Any]) -> str:
    if "distance_m" not in s or not s["commanded_distance_m"]:
        return "-"  # not measured, or a turn on the spot
    return f"{s['distance_m']:.2f} / {s['commanded_distance_m']:.1f}"


def _return_cell(s: Mapping[str, Any]) -> str:
    if "return_ci_low" not in s:
        return number(s.get("return"), ".1f")
    return f"{s['return']:.1f} ± {(s['return_ci_high'] - s['return_ci_low']) / 2:.1f}"


def command_cell(s: Mapping[str, Any]) -> str:
    """The mean command as ``vx, vy, yaw``."""
    if "cmd_vx" not in s:
        return "-"
    return f"{s['cmd_vx']:.2f}, {s['cmd_vy']:.2f}, {s['cmd_yaw_rate']:.2f}"


def comparison_table(results: Results, labels: Mapping[str, str] | None = None) -> list[str]:
    """Per condition: Oracle (true description; or the adapters' columns, ``adaptable``)
    against No Adaptation (nominal) and, when evaluated, the adaptive policy, on the same
    trials: survival with its 95 % Wilson interval, world-frame distance along the command
    (achieved / commanded, m) and return (mean ± 95 % CI half-width). ``labels`` renames rows
    (default :data:`~embodyrl.eval.descriptions.LABELS`)."""
    rows = nested(results)
    names = {**LABELS, **(labels or {})}
    order = (TRUE, ADAPTABLE, NOMINAL, ADAPTIVE, IMPLICIT)
    probes = [d for d in order if any(d in r for r in rows.values())]
    head = ["condition", "command (vx, vy, yaw)"]
    for d in probes:
        label = names[d]
        head += [f"{label}: survival [95% CI]", f"{label}: distance (m)", f"{label}: return"]
    body = []
    for cond, by_desc in rows.items():
        first = next(iter(by_desc.values()))
        cells = [cond, command_cell(first)]
        for d in probes:
            s = by_desc.get(d, {})
            cells += [survival_cell(s), _distance_cell(s), _return_cell(s)]
        body.append(cells)
    return markdown_table(head, body)


_DETAIL = (
    ("fell", "fell", ".2f"),
    ("overspeed", "over 15 rad/s", ".2f"),
    ("time_to_failure_s", "time to failure (s)", ".1f"),
    ("heading_deviation_rad", "heading dev. (rad)", ".2f"),
    ("tracking_xy", "tracking xy", ".2f"),
    ("tracking_yaw", "tracking yaw", ".2f"),
    ("vx", "vx (m/s)", ".2f"),
    ("vy", "vy (m/s)", ".2f"),
    ("yaw_rate", "yaw rate (rad/s)", ".2f"),
    ("joint_speed_p50", "joint speed p50", ".1f"),
    ("joint_speed_p99", "p99", ".1f"),
    ("joint_speed_max", "max (rad/s)", ".1f"),
)


def detail_table(results: Results) -> list[str]:
    """Per condition and description: why trials failed, per-axis achieved velocity (whole
    episode, zero after a failure) and the joint-speed distribution."""
    head = ["condition", "description", *(title for _, title, _ in _DETAIL)]
    body = [
        [cond, LABELS.get(desc, desc), *(number(s.get(key), fmt) for key, _, fmt in _DETAIL)]
        for cond, by_desc in nested(results).items()
        for desc, s in by_desc.items()
    ]
    return markdown_table(head, body)


_ESTIMATES = (
    ("trunk_mass_abs_error_kg", "trunk mass abs. error (kg)", ".2f"),
    ("trunk_mass_bias_kg", "trunk mass bias (kg)", "+.2f"),
    ("estimate_rmse", "joint RMSE (all)", ".4f"),
    *((f"estimate_rmse_{c}", c.replace("_", " "), ".4f") for c in ESTIMATED_COLUMNS),
)


_ALWAYS = ("trunk_mass_abs_error_kg", "trunk_mass_bias_kg", "estimate_rmse")


def estimate_table(results: Results) -> list[str]:
    """Per condition: the adaptive policy's estimates against the truth over the steps before
    failure (joint columns in description units, only those the adapter estimates; ``-`` for a
    latent adapter). Empty when no condition has an adaptive row."""
    rows = {c: d[ADAPTIVE] for c, d in nested(results).items() if ADAPTIVE in d}
    if not rows:
        return []
    shown = [e for e in _ESTIMATES if any(e[0] in s for s in rows.values()) or e[0] in _ALWAYS]
    head = ["condition", *(title for _, title, _ in shown)]
    body = [[c, *(number(s.get(key), fmt) for key, _, fmt in shown)] for c, s in rows.items()]
    return markdown_table(head, body)


def criteria_lines(verdicts: Mapping[str, Any]) -> list[str]:
    """One line per criterion: ``- fr_leg_0.3/survival: FAIL (0.00; needs >= 0.8)``."""
    lines = []
    for key, v in verdicts.items():
        if isinstance(v, Mapping):
            mark = "PASS" if v["passed"] else "**FAIL**"
            lines.append(
                f"- {key}: {mark} ({number(v['value'], '.3f')}; needs {v['op']} {v['threshold']:g})"
            )
        else:
            lines.append(f"- {key}: {'PASS' if v else '**FAIL**'}")
    return lines


def criteria_sentence(verdicts: Mapping[str, Any]) -> str:
    """The criteria in one line: ``Criteria met: 11 of 12. a 1.000 (>= 0.95); **b: FAIL**
    0.100 (>= 0.2); ...`` (a results page's compact form of :func:`criteria_lines`)."""
    parts, met = [], 0
    for key, v in verdicts.items():
        passed = bool(v["passed"]) if isinstance(v, Mapping) else bool(v)
        met += passed
        head = key if passed else f"**{key}: FAIL**"
        if isinstance(v, Mapping):
            head += f" {number(v['value'], '.3f')} ({v['op']} {v['threshold']:g})"
        parts.append(head)
    return f"Criteria met: {met} of {len(parts)}. " + "; ".join(parts) + "."


def failed_criteria(verdicts: Mapping[str, Any]) -> list[str]:
    """Names of the criteria that failed."""
    return [k for k, v in verdicts.items() if not (v["passed"] if isinstance(v, Mapping) else v)]


def protocol_line(protocol: Mapping[str, Any] | None) -> str:
    """One sentence saying how the numbers were measured."""
    if not protocol:
        return (
            "Protocol: not recorded (numbers from the old protocol: one deterministic "
            "trajectory per condition)."
        )
    return (
        f"Protocol: {protocol['trials']} trials per condition (seed {protocol['seed']}), "
        f"{protocol['episode_s']:g}-s episodes, deterministic policy, evaluation band of "
        "docs/evaluation.md (random start heading, small roll/pitch, narrow friction/motor/PD/"
        f"nominal draws, sensor noise {'on' if protocol['band']['sensor_noise'] else 'off'}), "
        f"failure = fall or any joint above {protocol['failure']['joint_speed_limit']} rad/s; "
        f"evaluated at commit `{protocol.get('commit', '?')[:12]}` on `policy.pt` with md5 "
        f"`{protocol.get('checkpoint_md5', '?')[:12]}`."
    )


__all__ = [
    "command_cell",
    "comparison_table",
    "criteria_lines",
    "criteria_sentence",
    "detail_table",
    "estimate_table",
    "failed_criteria",
    "markdown_table",
    "nested",
    "protocol_line",
    "survival_cell",
]
