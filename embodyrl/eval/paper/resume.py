"""Which saved (condition, model) pairs a rerun of an experiment keeps.

Every pair records the sha256 of the files its model ran (``source_sha256``: the base policy,
and the adapter or the implicit policy) and the commit it ran at. A rerun into the same folder
must share the experiment's trials (its resolved config without the model keys: trials, seed,
band, conditions, steps). Of the models it runs, it keeps the saved pairs whose files are
byte-identical, or whose files were converted into today's (an inference checkpoint's
``converted_from``: the same weights), and reruns the others; the pairs of models it does not
run stay in the file. So replacing one adapter, or adding a model, reruns only that model's
pairs, on the same trials as the rest. :func:`seed_partial` starts a folder from a published
experiment (``artifacts/paper_eval/<name>``), so a model added to the published tables runs its
own pairs only.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.eval.paper.config import ExperimentConfig, experiment_config
from embodyrl.inference import checkpoint_digests
from embodyrl.io import atomic_write, file_sha256

#: Experiment-config keys that say which models run and from which files, not which trials.
MODEL_KEYS = ("models", "policy", "adapters", "implicit")
#: The key of ``partial.json`` that holds :func:`trial_config`.
TRIALS = "trials"
#: An experiment's published results file (``recipes/evaluate.py`` writes it into out_dir).
RESULTS = "results.json"
#: Models that run the base policy with an adapter (the others: told a description).
ADAPTIVE = ("explicit", "latent")

__all__ = [
    "MODEL_KEYS",
    "RESULTS",
    "TRIALS",
    "model_fingerprints",
    "saved_pairs",
    "seed_partial",
    "seed_sources",
    "trial_config",
    "weight_aliases",
]


def trial_config(cfg: ExperimentConfig) -> dict[str, Any]:
    """``cfg`` without its model keys: what defines the trials every pair of a folder shares."""
    return {k: v for k, v in dataclasses.asdict(cfg).items() if k not in MODEL_KEYS}


def model_fingerprints(sources: Mapping[str, str], models: list[str]) -> dict[str, dict]:
    """``{model: {role: sha256}}`` of the files each model runs (``sources``: the base policy
    under ``policy``, adapters and the implicit policy under their model's name)."""
    sha = {name: file_sha256(path) for name, path in sources.items()}
    out = {}
    for model in models:
        if model == "implicit":
            out[model] = {"implicit": sha["implicit"]} if "implicit" in sha else {}
        elif model in ADAPTIVE:
            out[model] = {"policy": sha["policy"], "adapter": sha[model]}
        else:
            out[model] = {"policy": sha["policy"]}
    return out


def weight_aliases(sources: Mapping[str, str]) -> dict[str, set[str]]:
    """``{sha256 of a source file: every sha256 naming its weights}``: the file's own and, for
    an inference checkpoint, the training checkpoint it was converted from."""
    return {file_sha256(path): checkpoint_digests(path) for path in sources.values()}


def _same_weights(
    saved: Mapping[str, str] | None, now: Mapping[str, str], aliases: Mapping[str, set[str]]
) -> bool:
    """Whether a pair saved with files ``saved`` ran the weights of today's files ``now``."""
    return (
        saved is not None
        and saved.keys() == now.keys()
        and all(saved[role] in aliases.get(sha, {sha}) for role, sha in now.items())
    )


def saved_pairs(
    path: Path,
    trials: Mapping[str, Any],
    fingerprints: Mapping[str, Mapping[str, str]],
    aliases: Mapping[str, set[str]] | None = None,
) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]], int]:
    """(pairs kept for this run, pairs of models this run does not ask for, pairs to rerun)
    from ``path``: a pair of a model in ``fingerprints`` is kept when its files are the same,
    or ``aliases`` (:func:`weight_aliases`) say they hold the same weights (a "not trained"
    pair has none: it is kept until the model is trained); the other models' pairs are left as
    they were saved.

    Raises:
        ValueError: the saved run's trials differ (the message names the key).
    """
    if not path.is_file():
        return {}, {}, 0
    saved = json.loads(path.read_text())
    theirs = saved.get(TRIALS, {})
    for key in sorted(set(trials) | set(theirs)):
        if json.dumps(trials.get(key)) != json.dumps(theirs.get(key)):
            raise ValueError(
                f"{path}: its trials have {key}={theirs.get(key)!r}, this run's "
                f"{trials.get(key)!r}; use another out_dir or delete it to start again"
            )
    kept: dict[str, dict[str, Any]] = {}
    others: dict[str, dict[str, Any]] = {}
    rerun = 0
    for cond, by_model in saved.get("results", {}).items():
        for model, result in by_model.items():
            if model not in fingerprints:
                others.setdefault(cond, {})[model] = result
            elif _same_weights(result.get("source_sha256"), fingerprints[model], aliases or {}):
                kept.setdefault(cond, {})[model] = result
            else:
                rerun += 1
    return kept, others, rerun


def _results_file(path: Path) -> Path:
    """An experiment folder's results file, or ``path`` itself when it names a file."""
    return path / RESULTS if path.is_dir() else path


def seed_partial(partial: str | Path, published: str | Path) -> Path | None:
    """Start the partial results ``partial`` from a published experiment (its folder or its
    ``results.json``): its pairs become the saved pairs that the run keeps where their files
    are unchanged. Nothing is written when ``partial`` exists (that run resumes); returns the
    file written, or None. The published trials are its recorded ``trials`` or, in a file
    written before they were recorded, those of its ``protocol.config`` at its size; a run
    whose trials differ is refused by :func:`saved_pairs`.

    Raises:
        FileNotFoundError: no results file at ``published``.
        ValueError: the file is not an evaluation experiment's results (the message says why).
    """
    src = _results_file(Path(published))
    if not src.is_file():
        raise FileNotFoundError(f"seed_from={published}: {src} not found")
    doc = json.loads(src.read_text())
    protocol = doc.get("protocol") or {}
    if not isinstance(doc.get("results"), dict) or not (TRIALS in doc or "config" in protocol):
        raise ValueError(
            f"seed_from={published}: {src} is not an evaluation experiment's results (it needs "
            f"'results' and '{TRIALS}' or 'protocol.config'; experiment=identification trains, "
            "it has no pairs)"
        )
    out = Path(partial)
    if out.is_file():
        return None
    trials = doc.get(TRIALS) or trial_config(
        experiment_config(protocol["config"], protocol.get("size", "full"))
    )
    body = {"protocol": protocol, TRIALS: trials, "results": doc["results"]}
    out.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(out, json.dumps(body) + "\n")


def seed_sources(seed_from: str | None, experiments: list[str], every: bool) -> dict[str, Path]:
    """``{experiment: published results to start from}`` for ``seed_from``: one experiment's
    folder or results file, or with ``every`` (experiment=all) a folder of them named by
    experiment (e.g. ``artifacts/paper_eval``). ``experiments``: those that evaluate (an
    experiment that trains has no pairs). A missing file is refused before any work."""
    if not seed_from:
        return {}
    if not experiments:
        raise ValueError(
            f"seed_from={seed_from}: experiment=identification trains, it has no pairs"
        )
    seeds = {n: Path(seed_from) / n if every else Path(seed_from) for n in experiments}
    for name, path in seeds.items():
        if not _results_file(path).is_file():
            raise FileNotFoundError(f"seed_from={seed_from}: no {RESULTS} for {name} at {path}")
    return seeds
