"""Choose one checkpoint of a run on a validation seed, never on the test trials (issue 11).

Which hard conditions the description helps on moves between checkpoints of one run by more
than a change of settings moves it (docs/base_policy.md, runs 7-11), so judging a run by its
last checkpoint, or choosing among checkpoints on the test evaluation (seed 123), flatters it.
Here each candidate is evaluated as ``recipes/evaluate_locomotion.py`` does (the same
conditions, band and failure rule) but on a *validation* seed that must differ from the test
seed; the test evaluation then runs once, on the selected checkpoint.

The rule, fixed before any candidate is seen, ranks candidates by, in order:

1. criteria passed (checked on the true description);
2. *wins*: hard conditions where the Oracle's 95 % return interval lies above No Adaptation's;
3. fewest *reversals* (the Oracle's interval below No Adaptation's);
4. the mean Oracle - No Adaptation return over the hard conditions.

Ties go to the earlier candidate (the one trained less).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from embodyrl.checkpoint import load_checkpoint
from embodyrl.eval.conditions import as_conditions, check_criteria, evaluate_conditions
from embodyrl.eval.descriptions import NOMINAL, TRUE
from embodyrl.eval.metrics import FailureRule
from embodyrl.modules.loading import load_policy
from embodyrl.reports.adaptation import GAP, ORACLE_BELOW, gap_status
from embodyrl.reports.model_card import write_evaluation
from embodyrl.reports.tables import failed_criteria, markdown_table
from embodyrl.tasks.band import EvaluationBand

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


def check_validation_seed(seed: int, test_seed: int) -> None:
    """Refuse a validation seed equal to the test seed: the selection would see the test trials."""
    if seed == test_seed:
        raise ValueError(
            f"seed={seed} is the test seed (test_seed={test_seed}): the selection must not see "
            "the test trials; pick any other seed"
        )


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


def candidate_paths(entries: Sequence[str | Path]) -> list[Path]:
    """Checkpoint files, and for a folder every ``ckpt_*.pt`` in it (iteration order), in order."""
    paths: list[Path] = []
    for entry in map(Path, entries):
        if entry.is_dir():
            found = sorted(entry.glob("ckpt_*.pt"))
            if not found:
                raise FileNotFoundError(f"candidate folder {entry} holds no ckpt_*.pt files")
            paths += found
        elif entry.is_file():
            paths.append(entry)
        else:
            raise FileNotFoundError(f"candidate {entry} is neither a checkpoint file nor a folder")
    if len(set(paths)) != len(paths):
        raise ValueError(f"a candidate is listed twice: {[str(p) for p in paths]}")
    return paths


def candidate_label(path: Path, iteration: int) -> str:
    """``<run or artifact folder>@<iteration>``: tells candidates of several runs apart."""
    folder = path.parent.parent if path.parent.name == "checkpoints" else path.parent
    return f"{folder.name}@{iteration}"


def evaluate_candidate(
    checkpoint: str | Path,
    out_file: str | Path,
    *,
    conditions: Sequence[Any],
    hard: Sequence[Any],
    criteria: Mapping[str, Mapping[str, Any]],
    trials: int,
    seed: int,
    num_steps: int | None,
    band: EvaluationBand | None,
    rule: FailureRule,
    protocol: Mapping[str, Any],
) -> dict[str, Any]:
    """Evaluate one candidate (Oracle only on ``conditions``, Oracle and No Adaptation on
    ``hard``) and write it to ``out_file``; a file already there from the same checkpoint and
    protocol is read back instead (a killed selection resumes)."""
    out_file = Path(out_file)
    md5 = hashlib.md5(Path(checkpoint).read_bytes()).hexdigest()
    protocol = {**protocol, "checkpoint": str(checkpoint), "checkpoint_md5": md5}
    if out_file.is_file():
        done = json.loads(out_file.read_text())
        if done.get("protocol") == json.loads(json.dumps(protocol)):
            return done
    policy, state = load_policy(checkpoint)
    env_cfg = state["config"].get("env")
    hard_names = {c.name for c in as_conditions(hard)}
    others = [c for c in as_conditions(conditions) if c.name not in hard_names]
    kwargs = dict(
        trials=trials, seed=seed, num_steps=num_steps, env_cfg=env_cfg, band=band, rule=rule
    )
    results = dict(evaluate_conditions(policy, hard, descriptions=[TRUE, NOMINAL], **kwargs))
    if others:
        results.update(evaluate_conditions(policy, others, descriptions=[TRUE], **kwargs))
    verdicts = check_criteria(results, criteria)
    write_evaluation(out_file.parent, results, verdicts, protocol=protocol, filename=out_file.name)
    return json.loads(out_file.read_text())


def checkpoint_iteration(path: str | Path) -> int:
    """The training iteration a checkpoint was saved at (its counters)."""
    return int(load_checkpoint(path)["counters"]["iteration"])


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
    from embodyrl.eval.plots import figure_grid, save_figure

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
    "candidate_label",
    "candidate_paths",
    "check_validation_seed",
    "checkpoint_iteration",
    "evaluate_candidate",
    "plot_selection",
    "score_candidate",
    "select",
    "selection_lines",
    "selection_table",
]
