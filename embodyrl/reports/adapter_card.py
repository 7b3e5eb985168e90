"""Export a trained adapter run as an artifact folder with a model card.

:func:`export_adapter` copies a run's ``best.pt`` (as ``adapter.pt``), its ``metrics.csv`` and
the dataset's ``card.json`` (as ``dataset_card.json``) into a folder and writes
``training.json`` (what only the run folder knows: steps done, why training stopped, the
approximate wall-clock, the notes); :func:`render_adapter_card` then builds ``MODEL_CARD.md``
and ``learning_curve.png`` from the files in that folder only, so a card can be regenerated
later. An ``eval.json`` there (an ``evaluate_locomotion`` export with the ``adaptive`` row)
adds the closed-loop table. Every number comes from those files.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from embodyrl.checkpoint import load_checkpoint
from embodyrl.data.collect import BAND
from embodyrl.data.dataset import CARD
from embodyrl.data.union import dataset_paths, summed_counts
from embodyrl.eval.descriptions import ADAPTABLE, ADAPTIVE, NOMINAL, TRUE
from embodyrl.eval.plots import plot_learning_curves, read_metrics_csv
from embodyrl.inference import checkpoint_digests, convert_checkpoint
from embodyrl.io import atomic_write, file_md5, file_sha256
from embodyrl.modules.adapters import AdapterConfig, load_adapter, saved_config
from embodyrl.provenance import git_commit, machines_of
from embodyrl.reports.adaptation import combine
from embodyrl.reports.adaptation_table import adaptation_lines
from embodyrl.reports.lineage import read_lineage
from embodyrl.reports.model_card import evaluation_lines, load_lines
from embodyrl.reports.tables import comparison_table, markdown_table, nested
from embodyrl.training.adapter_sl import BEST, LATEST

__all__ = ["ADAPTER", "BASE_POLICY", "DATASET_CARD", "export_adapter", "render_adapter_card"]

ADAPTER, DATASET_CARD, METRICS, TRAINING = (
    "adapter.pt",
    "dataset_card.json",
    "metrics.csv",
    "training.json",
)
MODEL_CARD, CURVE, EVAL = "MODEL_CARD.md", "learning_curve.png", "eval.json"
LINEAGE = "lineage.json"
#: The committed base policy the card compares the dataset's base policy with.
BASE_POLICY = "artifacts/base_policy/policy.pt"
#: The base policy's evaluation told the truth in the adapters' columns (beside its eval.json).
ORACLE_EVAL = "eval_adaptable.json"
RMSE = "val/rmse_"
#: ``recipes/adapter_sl.py`` config entries that do not change what is trained.
NOT_TRAINING = ("logging", "run_name", "resume", "hydra")


def _stop_reason(latest: Mapping[str, Any]) -> str:
    """Why training ended: recorded in ``latest.pt`` by ``train_adapter``; inferred from its
    counters for runs from before it was recorded (or for an interrupted session)."""
    if latest.get("stopped"):
        return str(latest["stopped"])
    t = latest["config"]["train"]
    if latest["step"] >= t["max_steps"]:
        return "max_steps"
    if latest["bad_evals"] >= t["patience"]:
        return "early_stopping"
    if t.get("max_minutes"):
        return "max_minutes (or interrupted)"
    return "interrupted"


def _wall_clock(latest: Mapping[str, Any], started: Path, end: float) -> float | None:
    """Seconds trained: recorded by ``train_adapter``; for older runs, the time from the run
    folder's config to its last checkpoint (which counts any pause between resumes)."""
    if latest.get("wall_clock_s"):
        return float(latest["wall_clock_s"])
    return round(end - started.stat().st_mtime, 1) if started.is_file() else None


def export_adapter(run_dir: str | Path, out_dir: str | Path, notes: str = "") -> Path:
    """Copy the run's adapter, metrics and dataset card into ``out_dir``, write
    ``training.json`` and render the card. Returns the card's path.

    Raises:
        FileNotFoundError: the run folder, its ``best.pt`` / ``metrics.csv`` or the dataset
            card recorded in ``best.pt`` is missing (the message names the path).
    """
    run, out = Path(run_dir), Path(out_dir)
    if not run.is_dir():
        raise FileNotFoundError(f"run folder not found: {run}")
    best = run / BEST
    if not best.is_file():
        raise FileNotFoundError(
            f"{best} not found: the run has not finished a validation yet (train it longer)"
        )
    metrics = run / METRICS
    if not metrics.is_file():
        raise FileNotFoundError(f"metrics CSV not found: {metrics}")
    state = load_checkpoint(best)
    cards = [Path(p) / CARD for p in dataset_paths(state["dataset"]["path"])]
    for card in cards:
        if not card.is_file():
            raise FileNotFoundError(
                f"dataset card not found: {card} (a dataset path recorded in {best}); "
                "export where the dataset is, or restore it there"
            )
    latest = load_checkpoint(run / LATEST) if (run / LATEST).is_file() else state
    started = run / "config.yaml"  # written when the run started, kept on resume
    end = (run / LATEST if (run / LATEST).is_file() else best).stat().st_mtime
    training = {
        "source_run": str(run),
        "exported_at": git_commit(),
        "notes": notes,
        "steps": int(latest["step"]),
        "stopped": _stop_reason(latest),
        "bad_evals": int(latest["bad_evals"]),
        "wall_clock_s": _wall_clock(latest, started, end),
    }
    out.mkdir(parents=True, exist_ok=True)
    convert_checkpoint(best, out / ADAPTER)
    shutil.copyfile(metrics, out / METRICS)
    if len(cards) == 1:
        shutil.copyfile(cards[0], out / DATASET_CARD)
    else:  # a union: the list of its parts' cards, in training order
        parts = [json.loads(c.read_text()) for c in cards]
        atomic_write(out / DATASET_CARD, json.dumps(parts, indent=2, sort_keys=True) + "\n")
    atomic_write(out / TRAINING, json.dumps(training, indent=2))
    return render_adapter_card(out)


def target_line(cfg: AdapterConfig) -> str:
    """What the adapter was trained to output, in words."""
    columns = ", ".join(cfg.columns)
    if cfg.representation == "explicit":
        return f"the true joint columns {columns} and the trunk-mass description"
    if cfg.latent_target == "full":
        return "the frozen E_lat's latent of the whole true description (PD gains included)"
    return f"the frozen E_lat's latent of the true {columns}, canonical Go2 elsewhere"


def _groups(metrics: Mapping[str, Any]) -> list[str]:
    """Target groups of a checkpoint's validation metrics, in logged order."""
    return [
        k[len(RMSE) : -len("_norm")]
        for k in metrics
        if k.startswith(RMSE) and k.endswith("_norm") and k != f"{RMSE}all_norm"
    ]


def _overrides(prefix: str, value: Any) -> list[str]:
    """Hydra command-line overrides that set ``prefix`` to ``value`` (dicts flattened)."""
    if isinstance(value, Mapping):
        return [o for k, v in value.items() for o in _overrides(f"{prefix}.{k}", v)]
    return [f"{prefix}={json.dumps(value, separators=(',', ':'))}"]


def _collect_command(config: Mapping[str, Any]) -> str:
    parts = []
    for key, value in config.items():
        if isinstance(value, Mapping):
            parts += [f"++{o}" for o in _overrides(key, value)]  # may add keys, e.g. env.*
        else:
            parts += _overrides(key, value)
    return "python recipes/collect.py " + " ".join(parts).replace('"', "")


def _train_command(config: Mapping[str, Any]) -> str:
    parts = []
    for key, value in config.items():
        if key not in NOT_TRAINING:
            parts += _overrides(key, value)
    return "python recipes/adapter_sl.py " + " ".join(parts).replace('"', "")


def _sha_line(label: str, path: str | Path, expected: str) -> str:
    path = Path(path)
    if not path.is_file():
        return f"- {label} `{path}`: not found at render time"
    found = checkpoint_digests(path)
    verdict = "matches" if expected in found else f"does **not** match (sha256 {sorted(found)})"
    return f"- {label} `{path}` {verdict} (its own or its training checkpoint's sha256)"


def _dataset_lines(path: str, data: Mapping[str, Any]) -> list[str]:
    """The card's lines on the dataset trained from at ``path``, from its ``card.json``."""
    counts, split, grid = data["counts"], data["split"], data["grid"]
    return [
        f"- `{path}`: acting policy {data['config']['policy']}; trajectories: "
        f"{counts['trajectories_finished']:,} of {counts['trajectories_planned']:,} planned, "
        f"{data['steps_per_trajectory']:,} steps each ({counts['steps_finished']:,} steps)",
        f"  - split (val_fraction={data['config']['val_fraction']}): "
        + ", ".join(
            f"{s} {counts[s]['trajectories']:,} trajectories / {counts[s]['steps']:,} steps"
            for s in split
        ),
        f"  - grid: joint-limit scales {grid['joint_limit_scales']} x trunk-mass offsets "
        f"{grid['trunk_mass_offsets_kg']} kg, legs {grid['legs']}; {grid['rule']}",
        _nuisance_line(data),
        *[f"  - collected at commit `{c}`" for c in data.get("commits", [])],
    ]


def _nuisance_line(data: Mapping[str, Any]) -> str:
    """How the dataset drew its nuisance terms: the evaluation band's ranges, or the embodiment
    randomisation's with the overrides named."""
    terms = data["nuisance_terms"]
    if data["config"].get("nuisance_terms") == BAND:
        ranges = [
            f"{k} {v['range'][0]:g}-{v['range'][1]:g}" for k, v in terms.items() if "range" in v
        ]
        off = [k for k, v in terms.items() if v.get("enabled") is False]
        return (
            f"  - nuisance terms: the evaluation band's ranges ({', '.join(ranges)}); "
            f"off: {', '.join(off) or 'none'}"
        )
    return (
        "  - nuisance terms (friction, gains, strength, pushes, gravity, offsets): the embodiment "
        "randomisation's defaults at full range (no curriculum)"
        + (
            "; overridden: " + ", ".join(f"`{k}`" for k in terms)
            if terms
            else "; the base policy's training config overrides none of them"
        )
    )


def _eval_lines(out: Path, evaluation: Mapping[str, Any]) -> list[str]:
    results = nested(evaluation.get("results", {}))
    if not any(ADAPTIVE in rows for rows in results.values()):
        return ["## Closed-loop evaluation", "", f"`{EVAL}` holds no adaptive row: not shown.", ""]
    adapter = (evaluation.get("protocol") or {}).get("adapter") or {}
    same = adapter.get("checkpoint_md5") in checkpoint_digests(out / ADAPTER, file_md5)
    which = (
        f"evaluated adapter `{adapter.get('checkpoint', '?')}` (md5 "
        f"{str(adapter.get('checkpoint_md5'))[:12]}) "
        + ("is this card's `adapter.pt`" if same else "is **not** this card's `adapter.pt`")
    )
    return ["## Closed-loop evaluation", "", f"From `{EVAL}`; {which}.", "",
            *evaluation_lines(evaluation), ""]  # fmt: skip


def _headline(
    evaluation: Mapping[str, Any], chain: Mapping[str, Any] | None, base_eval: Path, label: str
) -> list[str]:
    """The card's opening table: the adaptive row against the Oracle and No Adaptation rows of
    the base policy's ``base_eval`` (and its ``eval_adaptable.json``, the Oracle of the
    adapters' columns) where they ran the same trials, then the share of the gap closed
    (:mod:`embodyrl.reports.adaptation`)."""
    rebuild = (
        f" Rebuild it from scratch: `{chain['rebuild']}`." if chain and chain.get("rebuild") else ""
    )
    results, report, why = nested(evaluation["results"]), None, f"`{base_eval}` not found"
    oracle_path = base_eval.parent / ORACLE_EVAL
    oracle = json.loads(oracle_path.read_text()) if oracle_path.is_file() else None
    if base_eval.is_file():
        base = json.loads(base_eval.read_text())
        try:
            report = combine(base, {label: evaluation}, oracle_eval=oracle)
        except ValueError as err:
            why = f"not compared with `{base_eval}`: {err}"
        else:
            base_rows = nested(base["results"])
            oracle_rows = nested(oracle["results"]) if oracle else base_rows
            key = ADAPTABLE if oracle else TRUE
            results = {c: {key: oracle_rows[c][key], NOMINAL: base_rows[c][NOMINAL], **rows}
                       for c, rows in results.items() if c in report["conditions"]}  # fmt: skip
    sources = f"`{base_eval}`" + (f" and `{oracle_path}`" if oracle else "")
    note = (
        f"Evaluated with the shipped base policy on the trials of its card; Oracle and No "
        f"Adaptation from {sources}, the same trials.{rebuild}"
        if report
        else f"Evaluated with the shipped base policy on the trials of its card ({why}).{rebuild}"
    )
    names = {ADAPTABLE: "Oracle"} if oracle else None
    lines = ["## Headline", "", *comparison_table(results, names), "", note, ""]
    return lines + (adaptation_lines(report, rows=False) + [""] if report else [])


def _lineage_lines(chain: Mapping[str, Any]) -> list[str]:
    """The stages that built the adapter (data included), as they were run."""
    lines = ["## Lineage (oldest first; the commands as they were run)", ""]
    if chain.get("rebuild"):
        lines += [f"Rebuild it from scratch, data included: `{chain['rebuild']}`", ""]
    for stage in chain["stages"]:
        commits = ", ".join(f"`{str(c)[:12]}`" for c in stage.get("commits", [])) or "-"
        lines += [f"- **{stage['stage']}** (commits {commits})", "", "  ```bash",
                  f"  {stage['command']}", "  ```", ""]  # fmt: skip
    return lines


def render_adapter_card(out_dir: str | Path, base_policy: str | Path = BASE_POLICY) -> Path:
    """Write ``out_dir/MODEL_CARD.md`` and ``out_dir/learning_curve.png`` from the files of
    ``out_dir`` (``adapter.pt``, ``metrics.csv``, ``dataset_card.json``, ``training.json``,
    optionally ``eval.json``); ``base_policy``'s sha256 is compared with the dataset's base
    policy at render time. Returns the card's path."""
    out = Path(out_dir)
    for name in (ADAPTER, METRICS, DATASET_CARD, TRAINING):
        if not (out / name).is_file():
            raise FileNotFoundError(f"{out / name} not found (export the run first)")
    module, state = load_adapter(out / ADAPTER)
    data = json.loads((out / DATASET_CARD).read_text())
    training = json.loads((out / TRAINING).read_text())
    a, metrics, cfg = state["adapter_config"], state["metrics"], state["config"]
    params = sum(p.numel() for p in module.module.parameters())
    groups = _groups(metrics)
    curve = read_metrics_csv(out / METRICS)
    keys = [f"{RMSE}{g}_norm" for g in groups] + [f"{RMSE}all_norm", "train/loss"]
    x = ("lineage_step",) if "lineage_step" in curve else ("step",)  # a merged lineage CSV
    plot_learning_curves(
        out / METRICS, out / CURVE, y_keys=[k for k in keys if k in curve], x_keys=x,
        title=out.name,
    )  # fmt: skip
    rows = [
        [g, f"{metrics[f'{RMSE}{g}_norm']:.4e}", f"{metrics.get(f'{RMSE}{g}', float('nan')):.4e}"]
        for g in groups
    ]
    rows.append(["all", f"{metrics[f'{RMSE}all_norm']:.4e}", "-"])
    datasets = data if isinstance(data, list) else [data]  # a list: a union (dataset=[...])
    union, base = len(datasets) > 1, datasets[0]["base_policy"]
    wall = training.get("wall_clock_s")
    evaluation = json.loads((out / EVAL).read_text()) if (out / EVAL).is_file() else {}
    chain = read_lineage(out / LINEAGE) if (out / LINEAGE).is_file() else None
    lines = [
        f"# {out.name}",
        "",
        "<!-- generated by embodyrl.reports.adapter_card.render_adapter_card from the files "
        "in this folder (recipes/export_adapter.py) -->",
        "",
        evaluation.get("notes") or training.get("notes", ""),
        "",
        *load_lines(out.name, "adapter"),
        "",
        *(
            _headline(evaluation, chain, Path(base_policy).parent / EVAL, a["representation"])
            if evaluation.get("results")
            else []
        ),
        "## Adapter",
        "",
        f"- representation: **{a['representation']}**, temporal encoder: **{a['encoder']}**, "
        f"window T = {a['window']} steps",
        f"- targets: {target_line(saved_config(state))}",
        f"- parameters: {params:,} (`{ADAPTER}`, {(out / ADAPTER).stat().st_size / 2**10:.0f} "
        "KiB; load with `embodyrl.modules.adapters.load_adapter`)",
        "- sizes (`AdapterConfig`): " + ", ".join(f"{k}={v}" for k, v in a.items()),
        "- features: "
        + ", ".join(state.get("features", {}).get("names", []))
        + " (scales: "
        + ", ".join(f"{k}={v}" for k, v in state.get("features", {}).items() if k != "names")
        + ")",
        "",
        f"## Validation RMSE of `{ADAPTER}` (best, step {state['step']})",
        "",
        *markdown_table(["group", "RMSE (normalised)", "RMSE (description units)"], rows),
        "",
        "Normalised: per (joint, channel) by the training split's mean and std, as the loss "
        "sees it; `all` (over every normalised channel) picked the best checkpoint.",
        "",
        "## Training",
        "",
        f"- steps: {training['steps']:,} of max_steps={cfg['train']['max_steps']:,}; "
        f"stopped by **{training['stopped']}** ({training['bad_evals']} validations without "
        f"a new best, patience {cfg['train']['patience']})",
        "- wall-clock: "
        + (f"{wall:.0f} s ({wall / 60:.1f} min)" if wall is not None else "not known")
        + " (approximate: from the run's config.yaml to its last checkpoint, pauses between "
        "resumes included)",
        *[f"- trained at commit `{c}`" for c in state.get("commits", [])],
        *[f"- trained on {m}" for m in machines_of(state).get("machines", [])],
        f"- exported from `{training['source_run']}` at commit `{training['exported_at']}`",
        "",
        "![learning curve](learning_curve.png)",
        "",
        "## Dataset" + ("s (DAgger union: windows drawn uniformly over all rows)" if union else ""),
        "",
        f"- card `{DATASET_CARD}` sha256 `{file_sha256(out / DATASET_CARD)}`",
        *[
            line
            for path, data in zip(dataset_paths(cfg["dataset"]), datasets, strict=True)
            for line in _dataset_lines(path, data)
        ],
        *(
            [f"- **the dataset grew since training**: the adapter saw {state['dataset']['counts']}"]
            if state["dataset"]["counts"] != summed_counts([d["counts"] for d in datasets])
            else []
        ),
        "",
        "## Base policy",
        "",
        f"- dataset's base policy: `{base['path']}`, sha256 `{base['sha256']}`",
        _sha_line("committed", base_policy, base["sha256"]),
        "",
        *(_lineage_lines(chain) if chain else [
            "## Reproduce", "", "```bash", *[_collect_command(d["config"]) for d in datasets],
            _train_command(cfg), "```", ""]),
    ]  # fmt: skip
    if evaluation:
        lines += _eval_lines(out, evaluation)
    lines += ["## Config", "", "```yaml", yaml.safe_dump(cfg, sort_keys=False), "```", ""]
    return atomic_write(out / MODEL_CARD, "\n".join(lines))
