"""Rank a run's candidate checkpoints evaluated on the validation seed
(:mod:`experiments.checkpoint_selection.candidates`) and render the choice.

The rule, fixed before any candidate is seen, ranks candidates by, in order:

1. criteria passed (checked on the true description);
2. *wins*: hard conditions where the Oracle's 95 % return interval lies above No Adaptation's;
3. fewest *reversals* (the Oracle's interval below No Adaptation's);
4. the mean Oracle - No Adaptation return over the hard conditions.

Ties go to the earlier candidate (the one trained less).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from embodyrl.eval.descriptions import NOMINAL, TRUE
from embodyrl.eval.plots import figure_grid, save_figure
from embodyrl.reports.adaptation import GAP, ORACLE_BELOW, gap_status
from embodyrl.reports.tables import failed_criteria, markdown_table

Results = Mapping[str, Mapping[str, Mapping[str, Any]]]


@dataclass(frozen=True)
class CandidateScore:
    """One candidate's standing under the selection rule (see the module docstring)."""

    label: str
    checkpoint: str
    iteration: int
    criteria_passed: int
    criteria_total: int
    failed: list[str]
    wins: list[str]
    reversals: list[str]
    mean_gap: float

    def rank_key(self) -> tuple[int, int, int, float]:
        """Larger is better: criteria, wins, fewer reversals, mean gap."""
        return (self.criteria_passed, len(self.wins), -len(self.reversals), self.mean_gap)


def score_candidate(
    label: str,
    checkpoint: str,
    iteration: int,
    results: Results,
    verdicts: Mapping[str, Any],
    hard: Sequence[str],
) -> CandidateScore:
    """Score one candidate's evaluation: ``results`` must hold the Oracle (``true``) and No
    Adaptation (``nominal``) rows of every hard condition."""
    missing = [c for c in hard if not {TRUE, NOMINAL} <= set(results.get(c, {}))]
    if missing:
        raise ValueError(
            f"{label}: hard conditions {missing} lack an Oracle or a No Adaptation row; "
            f"evaluated: {sorted(results)}"
        )
    status = {c: gap_status(results[c][TRUE], results[c][NOMINAL]) for c in hard}
    gaps = [results[c][TRUE]["return"] - results[c][NOMINAL]["return"] for c in hard]
    failed = [_failure(name, verdicts[name]) for name in failed_criteria(verdicts)]
    return CandidateScore(
        label=label,
        checkpoint=str(checkpoint),
        iteration=int(iteration),
        criteria_passed=len(verdicts) - len(failed),
        criteria_total=len(verdicts),
        failed=failed,
        wins=[c for c in hard if status[c] == GAP],
        reversals=[c for c in hard if status[c] == ORACLE_BELOW],
        mean_gap=sum(gaps) / len(gaps) if gaps else math.nan,
    )


def _failure(name: str, verdict: Mapping[str, Any]) -> str:
    """``"nominal_lateral/vy 0.18 (needs >= 0.2)"``."""
    value = verdict.get("value")
    shown = "undefined" if value is None else f"{value:.3g}"
    return f"{name} {shown} (needs {verdict['op']} {verdict['threshold']:g})"


def select(scores: Sequence[CandidateScore]) -> CandidateScore:
    """The best candidate under the rule; the earliest of equals."""
    if not scores:
        raise ValueError("no candidates to select from")
    best = scores[0]
    for s in scores[1:]:
        if s.rank_key() > best.rank_key():
            best = s
    return best


def selection_table(scores: Sequence[CandidateScore], selected: CandidateScore) -> list[str]:
    """Markdown: one row per candidate, the selected one marked."""
    rows = [
        [
            f"**{s.label}** (selected)" if s.label == selected.label else s.label,
            f"{s.criteria_passed} of {s.criteria_total}",
            ", ".join(s.failed) or "-",
            f"{len(s.wins)}: {', '.join(s.wins) or '-'}",
            f"{len(s.reversals)}: {', '.join(s.reversals) or '-'}",
            f"{s.mean_gap:+.1f}",
        ]
        for s in scores
    ]
    head = [
        "candidate",
        "criteria",
        "failed",
        "Oracle above No Ad.",
        "No Ad. above Oracle",
        "mean return gap",
    ]
    return markdown_table(head, rows)


def selection_lines(summary: Mapping[str, Any]) -> list[str]:
    """Markdown for a ``selection.json`` (registered in
    :data:`embodyrl.reports.results_doc.RESULT_FILES`): the protocol, the table, the choice."""
    scores = [CandidateScore(**c) for c in summary["candidates"]]
    selected = CandidateScore(**summary["selected"])
    p = summary["protocol"]
    return [
        f"Validation seed {p['seed']}, {p['trials']} trials a condition; Oracle and No "
        f"Adaptation on {', '.join(p['hard_conditions'])}. Rule: {summary['rule']}. "
        f"Command: `{summary['command']}` (commit {summary['commit'][:7]}).",
        "",
        *selection_table(scores, selected),
        "",
        f"Selected: **{selected.label}** (`{selected.checkpoint}`).",
    ]


def plot_selection(
    evaluations: Sequence[Mapping[str, Any]],
    scores: Sequence[CandidateScore],
    hard: Sequence[str],
    out_png: str | Path,
) -> Path:
    """Per hard condition, Oracle - No Adaptation return (with the two intervals' combined
    half-width) across the candidates, and the criteria passed."""
    cols = 4
    rows = math.ceil((len(hard) + 1) / cols)
    fig, axes = figure_grid(rows, cols, width=3.6, height=2.6)
    x = list(range(len(scores)))
    for ax, cond in zip(axes.flat, hard, strict=False):
        diff, half = [], []
        for ev in evaluations:
            o, n = ev["results"][cond][TRUE], ev["results"][cond][NOMINAL]
            diff.append(o["return"] - n["return"])
            half.append(
                math.hypot(o["return_ci_high"] - o["return"], n["return_ci_high"] - n["return"])
            )
        ax.errorbar(x, diff, yerr=half, marker="o", capsize=3)
        ax.axhline(0.0, color="grey", lw=0.8)
        ax.set_title(cond, fontsize="small")
        ax.set_ylabel("Oracle - No Ad. return", fontsize="x-small")
    ax = axes.flat[len(hard)]
    ax.plot(x, [s.criteria_passed for s in scores], marker="s", label="criteria passed")
    ax.plot(x, [len(s.wins) for s in scores], marker="o", label="Oracle above No Ad.")
    ax.legend(fontsize="x-small")
    ax.set_title("rule", fontsize="small")
    for a in axes.flat[len(hard) + 1 :]:
        a.set_visible(False)
    for a in axes.flat:
        a.set_xticks(x, [s.label for s in scores], rotation=60, fontsize="x-small")
    return save_figure(fig, out_png, "Checkpoint selection on the validation seed")


__all__ = [
    "CandidateScore",
    "plot_selection",
    "score_candidate",
    "select",
    "selection_lines",
    "selection_table",
]
