"""Export a trained run as a small, self-describing artifact folder with a model card.

``eval.json`` holds everything the card says about evaluation (results, criteria, protocol,
notes, videos); :func:`render_card` turns it and ``policy.pt`` into ``MODEL_CARD.md``, so a
card is regenerated from files (``python recipes/render_results.py``), never edited by hand.
"""

from __future__ import annotations

import csv
import json
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from embodyrl.checkpoint import load_checkpoint
from embodyrl.eval.descriptions import IMPLICIT
from embodyrl.eval.plots import plot_eval_curves, plot_learning_curves
from embodyrl.inference import convert_checkpoint
from embodyrl.io import atomic_write
from embodyrl.provenance import LINEAGE_FILE, git_commit, lineage
from embodyrl.reports.budget import budget_lines
from embodyrl.reports.lineage import read_lineage, write_lineage
from embodyrl.reports.tables import (
    comparison_table,
    criteria_lines,
    detail_table,
    estimate_table,
    failed_criteria,
    protocol_line,
)

CURVE_KEYS = ("eval/return", "eval/tracking_xy", "train/episode_return", "train/tracking_xy")


LINEAGE = LINEAGE_FILE


def card_lineage(out_dir: str | Path, state: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The card's lineage, newest first: frozen in ``out_dir/lineage.json`` when the policy was
    exported (its ancestors' paths may since have been taken over by newer policies), else
    computed from ``state`` now."""
    frozen = Path(out_dir) / LINEAGE
    if frozen.is_file():
        return list(reversed(read_lineage(frozen)["stages"]))
    return lineage(state)


def _lineage_lines(chain: list[dict[str, Any]]) -> list[str]:
    if len(chain) < 2:
        return []
    # The machine column only once some stage recorded its machine (older runs did not).
    machines = any(run.get("machines") for run in chain)
    lines = [
        "## Lineage (oldest first: each stage started from the weights of the one above)",
        "",
        "| stage | run | started from | iterations | frames | wall-clock (min) | resumes "
        "| commits |" + (" machine |" if machines else ""),
        "|---|---|---|---|---|---|---|---|" + ("---|" if machines else ""),
    ]
    for run in reversed(chain):
        if run.get("missing"):
            lines.append(f"| | `{run['run_name']}` (not found) | | | | | | |" + " |" * machines)
            continue
        commits = ", ".join(f"`{str(c)[:12]}`" for c in run.get("commits", [])) or "-"
        machine = f" {'; '.join(run.get('machines', [])) or '-'} |" if machines else ""
        lines.append(
            f"| {run.get('stage', '')} | {run['run_name']} | `{run.get('init_from', '-')}` | "
            f"{run['iteration']} | "
            f"{run['frames']:,} | {run['wall_clock_s'] / 60:.1f} | {run['resumes']} | {commits} |"
            + machine
        )
    found = [r for r in chain if not r.get("missing")]
    lines += [
        "",
        f"From scratch: {sum(r['frames'] for r in found):,} frames, "
        f"{sum(r['wall_clock_s'] for r in found) / 60:.1f} min of training, "
        f"{sum(r['resumes'] for r in found)} resumes. The commands as they were run:",
        "",
        "```bash",
        *[r["command"] for r in reversed(found) if r.get("command")],
        "```",
        "",
    ]
    return lines


def _eval_curve_lines(out: Path) -> list[str]:
    """Write ``out/eval_curves.png`` from ``out/metrics.csv``'s periodic evaluation and return
    the card's section embedding it (none when the run logged no ``eval/<condition>/``)."""
    csv_path = out / "metrics.csv"
    if not csv_path.is_file() or not plot_eval_curves(
        csv_path, out / "eval_curves.png", title=f"{out.name}: periodic evaluation"
    ):
        return []
    return [
        "## Periodic evaluation during training, per condition",
        "",
        "From `metrics.csv` (`eval/<condition>/<metric>`; `eval/<metric>` is the nominal robot "
        "under random commands): deterministic policy, the same trials at every evaluation "
        "(how many, how long and how often: `eval:` in the config below), not the protocol "
        "of the evaluation above. Dashed, where logged: No Adaptation.",
        "",
        "![periodic evaluation per condition](eval_curves.png)",
        "",
    ]


def evaluation_lines(evaluation: Mapping[str, Any]) -> list[str]:
    """The card's evaluation section (also used for docs/results.md)."""
    results, verdicts = evaluation["results"], evaluation.get("criteria", {})
    failed = failed_criteria(verdicts)
    verdict = (
        f"**Fails {len(failed)} of {len(verdicts)} criteria: {', '.join(failed)}.**"
        if failed
        else f"Meets all {len(verdicts)} criteria."
    )
    command = (evaluation.get("protocol") or {}).get("command")
    reproduce = (
        ["", "The command that measured it, as it was run (its paths as they were then):", "",
         f"```\n{command}\n```"]
        if command
        else []
    )  # fmt: skip
    estimates = estimate_table(results)
    if estimates:
        estimates = ["", "### The adaptive policy's estimates against the truth", "", *estimates]
    implicit = any(IMPLICIT in rows for rows in results.values())
    rows_are = (
        "Implicit = the implicit policy, which reads its history window and no description (one "
        "row per condition)."
        if implicit
        else "Oracle = the true description; No Adaptation = the canonical Go2's description, on "
        "the same trials."
    )
    return [
        protocol_line(evaluation.get("protocol")),
        "",
        f"{rows_are} Distance: world-frame progress along the commanded direction, achieved / "
        "commanded. Steps after a failure count as zero everywhere.",
        "",
        *comparison_table(results),
        "",
        *detail_table(results),
        *estimates,
        "",
        f"### Acceptance criteria ({'the implicit policy' if implicit else 'true description'})",
        "",
        verdict,
        "",
        *criteria_lines(verdicts),
        *reproduce,
    ]


def _headline(evaluation: Mapping[str, Any]) -> list[str]:
    """The card's opening table (Oracle against No Adaptation, the adaptive row if any)."""
    failed = failed_criteria(evaluation.get("criteria", {}))
    total = len(evaluation.get("criteria", {}))
    verdict = (f"fails {len(failed)} of {total} criteria ({', '.join(failed)})" if failed
               else f"meets all {total} criteria")  # fmt: skip
    return [*comparison_table(evaluation["results"]), "", f"On its card's criteria it {verdict}."]


def load_lines(name: str, kind: str = "policy") -> list[str]:
    """How a user loads shipped model ``name`` (a zoo name)."""
    call = (
        f'policy, state = zoo.load_policy("{name}")'
        if kind == "policy"
        else f'actor, states = zoo.load_adaptive_policy("base_policy", "{name}")'
    )
    return ["```python", "from embodyrl import zoo", "", call, "```"]


def render_card(out_dir: str | Path, state: Mapping[str, Any] | None = None) -> Path:
    """Write ``out_dir/MODEL_CARD.md`` from ``out_dir/eval.json``, ``lineage.json`` and the
    checkpoint ``state`` (default: ``out_dir/policy.pt``). Returns the card's path."""
    out = Path(out_dir)
    if state is None:
        state = load_checkpoint(out / "policy.pt")
    evaluation = json.loads((out / "eval.json").read_text())
    protocol = evaluation.get("protocol") or {}
    c = state["counters"]
    size_mb = (out / "policy.pt").stat().st_size / 2**20
    rebuild = read_lineage(out / LINEAGE)["rebuild"] if (out / LINEAGE).is_file() else None
    source = state.get("converted_from")
    chain = card_lineage(out, state)
    lines = [
        f"# {out.name}",
        "",
        "<!-- generated by `python recipes/render_results.py` from eval.json, lineage.json and "
        "policy.pt -->",
        "",
        evaluation.get("notes", ""),
        "",
        *load_lines(out.name),
        "",
        f"Evaluate it on its card's criteria: `python recipes/evaluate_locomotion.py "
        f"checkpoint={out.name}`"
        + (f"; rebuild it from scratch: `{rebuild}`." if rebuild else "."),
        "",
        "## Headline",
        "",
        *_headline(evaluation),
        "",
        "## Checkpoint",
        f"- `policy.pt` ({size_mb:.1f} MB): "
        + ("an inference checkpoint (weights, model and env config; `init_from=` it to train on)"
           if source else "a training checkpoint (`resume=` it to continue training)"),
        *([f"- converted from `{source['path']}` (sha256 `{source['sha256'][:12]}`, md5 "
           f"`{source.get('md5', '?')[:12]}`), whose actions this one reproduces exactly; the "
           "evaluation below ran on "
           + ("that file" if protocol.get("checkpoint_sha256") in (None, source["sha256"])
              else "this one")] if source else []),
        *[f"- trained at commit `{c}`" for c in dict.fromkeys(state.get("commits", []))],
        f"- exported at commit `{evaluation.get('exported_at', protocol.get('commit', '?'))}`",
        f"- frames: {c['frames']:,} in {c['iteration']} PPO iterations (last stage)",
        *budget_lines(state, out.parent / "base_policy" / LINEAGE, chain),
        f"- wall-clock: {c['wall_clock_s'] / 60:.1f} min (training loop, all segments)",
        f"- resumes: {c['resumes']}",
        "",
        "## Evaluation",
        "",
        *evaluation_lines(evaluation),
        "",
        *_lineage_lines(chain),
    ]  # fmt: skip
    if (out / "learning_curve.png").is_file():
        lines += ["## Learning curve", "", "![learning curve](learning_curve.png)", ""]
    lines += _eval_curve_lines(out)
    videos = evaluation.get("videos", [])
    if videos:
        lines += ["## Videos (deterministic policy, trial 0 of each condition, real time)", ""]
        lines += [f"{Path(v).stem}: ![{Path(v).stem}]({v})" + "\n" for v in videos]
    config = yaml.safe_dump(state["config"], sort_keys=False)
    lines += ["## Config", "", "```yaml", config, "```"]
    return atomic_write(out / "MODEL_CARD.md", "\n".join(lines))


def write_evaluation(
    out_dir: str | Path,
    results: Mapping[str, Any],
    verdicts: Mapping[str, Any],
    *,
    notes: str = "",
    videos: Sequence[str | Path] = (),
    protocol: Mapping[str, Any] | None = None,
    filename: str = "eval.json",
) -> Path:
    """Write ``out_dir/<filename>`` (videos are copied into ``out_dir`` when elsewhere)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = []
    for video in map(Path, videos):
        if video.parent.resolve() != out.resolve():
            shutil.copyfile(video, out / video.name)
        names.append(video.name)
    evaluation = {
        "exported_at": git_commit(),
        "notes": notes,
        "protocol": dict(protocol) if protocol else None,
        "results": results,
        "criteria": verdicts,
        "videos": names,
    }
    return atomic_write(out / filename, json.dumps(evaluation, indent=2))


def export_training(
    checkpoint: str | Path, out_dir: str | Path, lineage_parent: str | Path | None = None
) -> dict:
    """Write the checkpoint's inference form to ``out_dir/policy.pt`` (unless the checkpoint
    already is that file), copy its metrics CSV and a
    learning-curve PNG to ``out_dir`` and freeze its lineage (``lineage_parent``: where its
    ``init_from`` parent lives now, if it moved). Returns the checkpoint's state."""
    checkpoint, out = Path(checkpoint), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    state = load_checkpoint(checkpoint)
    if checkpoint.resolve() == (out / "policy.pt").resolve():
        return state
    convert_checkpoint(checkpoint, out / "policy.pt")
    run_dir = Path(state.get("run_dir", checkpoint.parent.parent))
    metrics_csv = run_dir / "metrics.csv"
    if metrics_csv.is_file():
        shutil.copyfile(metrics_csv, out / "metrics.csv")
        with open(metrics_csv, newline="") as f:
            columns = next(csv.reader(f), [])
        keys = tuple(k for k in CURVE_KEYS if k in columns)
        if keys:
            plot_learning_curves(
                metrics_csv, out / "learning_curve.png", y_keys=keys, title=out.name
            )
    parent = str(lineage_parent) if lineage_parent else None
    write_lineage(out / LINEAGE, None, list(reversed(lineage(state, parent=parent))))
    return state


def export_run(
    checkpoint: str | Path,
    out_dir: str | Path,
    results: Mapping[str, Any],
    verdicts: Mapping[str, Any],
    lineage_parent: str | Path | None = None,
    **details: Any,
) -> Path:
    """:func:`export_training`, then write ``eval.json`` (``details``: the keywords of
    :func:`write_evaluation`: notes, videos, protocol) and render ``MODEL_CARD.md``.
    Returns the card's path."""
    export_training(checkpoint, out_dir, lineage_parent)
    write_evaluation(out_dir, results, verdicts, **details)
    return render_card(out_dir)  # from the exported policy.pt, not the training checkpoint


__all__ = [
    "LINEAGE",
    "card_lineage",
    "evaluation_lines",
    "export_run",
    "export_training",
    "load_lines",
    "render_card",
    "write_evaluation",
]
