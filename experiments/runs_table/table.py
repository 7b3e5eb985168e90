"""The table of training runs (docs/results.md): settings, frames, wall-clock and outcome.

:func:`run_rows` reads each artifact folder's ``policy.pt`` (the safe loader) and, when there
is one, its ``eval.json``; the result is what ``experiments/runs_table/run.py`` writes to
``runs.json`` and :func:`runs_lines` renders (registered in
:data:`embodyrl.reports.results_doc.RESULT_FILES`).

Settings: a run's ``config`` holds the overrides of its preset and command line, not the
resolved config. A run's settings cell lists the :data:`SETTINGS` keys its config sets to a
value that not every run of the table shares (a key every run sets alike tells the runs
apart no more than the defaults do), plus the reward scales that differ from
:data:`embodyrl.envs.config.DEFAULT_REWARD_SCALES`. Iterations, frames and wall-clock are
the checkpoint's counters (all training segments of this run, not its ancestors: the
``started from`` column names the parent, and the model card's lineage table adds them up).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from embodyrl.checkpoint import load_checkpoint
from embodyrl.envs.config import DEFAULT_REWARD_SCALES
from embodyrl.eval.descriptions import NOMINAL, TRUE
from embodyrl.reports.adaptation import GAP, ORACLE_BELOW, gap_status
from embodyrl.reports.model_card import card_lineage
from embodyrl.reports.tables import failed_criteria, markdown_table, nested

#: Config keys (dotted, ``*`` matches any part) that tell the runs apart.
SETTINGS: tuple[str, ...] = (
    "env.sensor_noise.enabled",
    "env.clamp_targets_to_joint_range",
    "env.privileged_heading",
    "env.terminate_above_joint_speed",
    "env.commands.axis_only_prob",
    "env.rewards.tracking_sigma",
    "randomization.terms.*",  # a term switched off (false) and its prob / curriculum
    "randomization.mid_episode_prob",
    "randomization.curriculum.*",
    "ppo.lr",
    "ppo.lr_schedule",
    "ppo.entropy_coeff",
    "model.actor_previous_action",
)
SCALES = "env.rewards.scales."


def _flat(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in config.items():
        if isinstance(value, Mapping):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _tracked(key: str, value: Any) -> bool:
    scalar = value is None or isinstance(value, bool | int | float | str)
    return scalar and any(fnmatchcase(key, pattern) for pattern in SETTINGS)


def _settings(configs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per run: the tracked keys whose value is not the same in every run, and the reward
    scales that differ from the defaults."""
    flats = [_flat(c) for c in configs]
    tracked = [{k: v for k, v in f.items() if _tracked(k, v)} for f in flats]
    shared = set()
    if len(tracked) > 1:
        first, rest = tracked[0], tracked[1:]
        shared = {k for k, v in first.items() if all(k in t and t[k] == v for t in rest)}
    out = []
    for flat, keys in zip(flats, tracked, strict=True):
        row = {k: v for k, v in keys.items() if k not in shared}
        for key, value in flat.items():
            term = key.removeprefix(SCALES)
            if key.startswith(SCALES) and DEFAULT_REWARD_SCALES.get(term) != value:
                row[f"rewards.{term}"] = value
        out.append(row)
    return out


def _description_matters(results: Mapping[str, Any]) -> dict[str, Any] | None:
    """Hard conditions (not ``nominal`` / ``nominal_*``) with both an Oracle and a No
    Adaptation row; those where the Oracle's return interval lies above No Adaptation's, and
    (``reversed``) those where it lies below."""
    probed = {
        cond: (rows[TRUE], rows[NOMINAL])
        for cond, rows in nested(results).items()
        if cond != "nominal" and not cond.startswith("nominal_")
        if all("return_ci_low" in rows.get(d, {}) for d in (TRUE, NOMINAL))
    }
    if not probed:
        return None
    status = {c: gap_status(o, n) for c, (o, n) in probed.items()}
    above = [c for c, st in status.items() if st == GAP]
    below = [c for c, st in status.items() if st == ORACLE_BELOW]
    return {"k": len(above), "n": len(probed), "conditions": above, "reversed": below}


def _validation_outcome(artifact: Path) -> dict[str, Any] | None:
    """A run judged on the validation seed only: which candidate its ``selection.json`` chose."""
    path = artifact / "selection.json"
    if not path.is_file():
        return None
    selection = json.loads(path.read_text())
    return {"validation_only": True, "selected": selection["selected"]["label"]}


def _outcome(artifact: Path) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    path = artifact / "eval.json"
    if not path.is_file():
        return _validation_outcome(artifact), None
    evaluation = json.loads(path.read_text())
    verdicts = evaluation.get("criteria") or {}
    failed = failed_criteria(verdicts)
    criteria = {"passed": len(verdicts) - len(failed), "total": len(verdicts), "failed": failed}
    return criteria, _description_matters(evaluation.get("results") or {})


def planned_iterations(config: Mapping[str, Any]) -> int | None:
    """The iterations a run's ``total_frames`` asks for (None where the config lacks them)."""
    try:
        per_iteration = int(config["num_envs"]) * int(config["steps_per_env"])
        return -(-int(config["total_frames"]) // per_iteration)
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return None


def run_rows(artifacts: Sequence[str | Path]) -> dict[str, Any]:
    """The runs table's data (JSON-ready) for the given artifact folders, in that order."""
    artifacts = [Path(a) for a in artifacts]
    states = [load_checkpoint(a / "policy.pt") for a in artifacts]
    configs = [s.get("config") or {} for s in states]
    runs = []
    for artifact, state, settings in zip(artifacts, states, _settings(configs), strict=True):
        c, cfg = state["counters"], state.get("config") or {}
        criteria, matters = _outcome(artifact)
        runs.append(
            {
                "artifact": artifact.name,
                "run_name": cfg.get("run_name", "?"),
                "init_from": card_lineage(artifact, state)[0].get("init_from"),
                "settings": settings,
                "iterations": c["iteration"],
                "planned_iterations": planned_iterations(cfg),
                "frames": c["frames"],
                "wall_clock_min": round(c["wall_clock_s"] / 60, 1),
                "resumes": c.get("resumes", 0),
                "criteria": criteria,
                "description_matters": matters,
            }
        )
    return {"settings_keys": list(SETTINGS), "runs": runs}


def _value(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return json.dumps(value)  # true / false / null, as in the YAML config
    return f"{value:g}" if isinstance(value, float) else str(value)


def _outcome_cell(criteria: Mapping[str, Any] | None, run: Mapping[str, Any]) -> str:
    if criteria is None:
        planned = run.get("planned_iterations")
        if planned is not None and run["iterations"] < planned:
            return f"stopped at iteration {run['iterations']} of {planned}; not evaluated"
        return "not evaluated (no eval.json)"
    if criteria.get("validation_only"):
        return (
            "validation seed only: no test evaluation; its selection (selection.json) chose "
            f"{criteria['selected']}"
        )
    cell = f"{criteria['passed']} of {criteria['total']} criteria"
    return cell + (f"; fails {', '.join(criteria['failed'])}" if criteria["failed"] else "")


def _matters_cell(matters: Mapping[str, Any] | None) -> str:
    if matters is None:
        return "-"
    names = f" ({', '.join(matters['conditions'])})" if matters["conditions"] else ""
    cell = f"{matters['k']} of {matters['n']}{names}"
    reverse = matters.get("reversed") or []
    if reverse:
        cell += f"; No Adaptation above in {len(reverse)} ({', '.join(reverse)})"
    return cell


def runs_lines(data: Mapping[str, Any]) -> list[str]:
    """The runs table (markdown lines) from :func:`run_rows`' data."""
    head = [
        "run",
        "started from",
        "settings (that differ between runs)",
        "iterations",
        "frames",
        "wall-clock (min)",
        "outcome",
        "description matters in",
    ]
    body = [
        [
            f"{r['artifact']} (`{r['run_name']}`)",
            f"`{r['init_from']}`" if r["init_from"] else "scratch",
            "<br>".join(f"{k}={_value(v)}" for k, v in r["settings"].items()) or "-",
            str(r["iterations"]),
            f"{r['frames']:,}",
            f"{r['wall_clock_min']:.1f}",
            _outcome_cell(r["criteria"], r),
            _matters_cell(r["description_matters"]),
        ]
        for r in data["runs"]
    ]
    return [
        *markdown_table(head, body),
        "",
        "Settings: the run's config overrides among "
        + ", ".join(f"`{k}`" for k in data["settings_keys"])
        + " that not every run shares, and reward scales that differ from the defaults. "
        "Iterations, frames and wall-clock: this run's checkpoint counters (its own training "
        "segments, not its parent's). Outcome: the criteria recorded in its `eval.json`. "
        "Description matters in k of n: hard conditions (not `nominal*`) where the Oracle's "
        "return 95 % interval lies above No Adaptation's (and where it lies below).",
    ]


__all__ = ["SETTINGS", "run_rows", "runs_lines"]
