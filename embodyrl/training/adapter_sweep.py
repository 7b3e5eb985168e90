"""Adapter sweeps: one adapter per variant on the same data, seed and budget
(``recipes/adapter_sweep.py``).

A variant is a set of overrides of the ``adapter:`` section (``{"encoder": "gru"}``,
``{"window": 50}``); every variant is trained by :func:`embodyrl.training.adapter_sl.
train_adapter` in ``<out_dir>/runs/<variant>/`` with the same ``train.max_steps`` and
``train.max_minutes`` (the budget). The sweep writes ``<out_dir>/<name>.json`` after every
variant (atomically): the protocol (dataset and its card's hash and counts, the base policy's
sha256 from the card, budget, seed, commit) and per variant the best validation RMSE per
target group (:class:`embodyrl.data.targets.GroupErrors`: ``<group>_norm`` normalised, as
the loss sees it; ``<group>`` in description units; ``all_norm`` over all normalised
channels), the steps done, the wall-clock of its training calls, the parameter count and
which budget stopped it (a time budget favours fast encoders: compare ``steps``), and for an
explicit adapter its errors body by body (:mod:`embodyrl.data.body_errors`: the restricted
leg's range width and the trunk mass, on bodies whose restriction reaches the gait and on those
where it cannot).

Resumable: a variant whose run folder holds ``sweep_result.json`` for the same budget is not
trained again; one stopped midway continues through ``train_adapter``'s resume, whose
``max_minutes`` counts the training time of every session. A signal (SIGINT, SIGTERM,
SIGHUP) stops the sweep after the variant in flight saves; that variant is not recorded.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tqdm import tqdm

from embodyrl.checkpoint import load_checkpoint
from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.data import dataset_paths
from embodyrl.data.body_errors import checkpoint_body_errors
from embodyrl.data.dataset import CARD
from embodyrl.io import atomic_write, file_sha256
from embodyrl.modules.adapters import AdapterConfig, load_adapter
from embodyrl.provenance import git_commit
from embodyrl.signals import Interrupted
from embodyrl.training.adapter_sl import BEST, BUDGET, LATEST, train_adapter

__all__ = ["RESULT", "SWEEPS", "WINDOWS", "run_named_sweep", "run_sweep", "sweep_variants"]

RESULT = "sweep_result.json"  # a finished variant's entry, in its run folder
BODY_STRIDE = 10  # body_errors on every 10th validation window
STATE = "sweep_state.json"  # wall-clock of the variant's training calls so far
WINDOWS = (5, 10, 20, 50, 100)

#: The named sweeps: variant name -> overrides of the ``adapter:`` section.
SWEEPS: dict[str, dict[str, dict[str, Any]]] = {
    "encoders": {
        enc: {"representation": "explicit", "encoder": enc, "window": 20}
        for enc in ("lstm", "gru", "mlp", "transformer")
    },
    "windows": {
        f"T{t}": {"representation": "explicit", "encoder": "lstm", "window": t} for t in WINDOWS
    },
}


def sweep_variants(name: str) -> dict[str, dict[str, Any]]:
    """The variants of a named sweep; an unknown name is a ``ValueError`` naming it."""
    if name not in SWEEPS:
        raise ValueError(f"unknown sweep {name!r}; known sweeps: {sorted(SWEEPS)}")
    return SWEEPS[name]


def _check_budget(budget: Mapping[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(budget) - set(BUDGET))
    if unknown:
        raise ValueError(f"unknown budget keys {unknown}; allowed: {list(BUDGET)}")
    return {k: budget.get(k) for k in BUDGET}


def _variant_config(base_cfg: dict, name: str, overrides: Mapping[str, Any], budget: dict) -> dict:
    """The run config of one variant (its overrides checked against ``AdapterConfig``)."""
    adapter = {**base_cfg["adapter"], **overrides}
    dataclass_from_dict(AdapterConfig, adapter, f"sweep variant {name!r} adapter")
    return {**base_cfg, "adapter": adapter, "train": {**base_cfg["train"], **budget}}


def _check_run_dir(run_dir: Path, cfg: dict) -> None:
    """A run folder holding another run (dataset, seed or adapter) is refused, naming it."""
    if not (run_dir / LATEST).is_file():
        return
    saved = load_checkpoint(run_dir / LATEST)["config"]
    wanted = {"dataset": str(cfg["dataset"]), "seed": cfg["seed"], **cfg["adapter"]}
    have = {"dataset": str(saved["dataset"]), "seed": saved["seed"], **saved["adapter"]}
    differ = {k: (have.get(k), v) for k, v in wanted.items() if have.get(k) != v}
    if differ:
        raise ValueError(
            f"{run_dir} holds another run (saved vs wanted: {differ}); use another out_dir"
        )


def _read_json(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _write_json(path: Path, value: dict) -> None:
    atomic_write(path, json.dumps(to_plain(value), indent=2, sort_keys=False) + "\n")


def _spent_seconds(run_dir: Path) -> float:
    """Seconds of the variant's earlier training calls; a call killed midway counts up to its
    last ``latest.pt`` (what it did after that is lost and redone)."""
    state = _read_json(run_dir / STATE) or {"seconds": 0.0}
    if state.get("running_since") is not None and (run_dir / LATEST).is_file():
        end = (run_dir / LATEST).stat().st_mtime
        state["seconds"] += max(0.0, end - state["running_since"])
    return float(state["seconds"])


def _train_variant(cfg: dict, run_dir: Path, name: str) -> tuple[dict, float]:
    """``train_adapter`` to the budget (its ``max_minutes`` counts the training of every
    session, so a killed and rerun variant trains no longer); (its result, the seconds of its
    ``train_adapter`` calls so far). A variant stopped by a signal raises
    :class:`~embodyrl.signals.Interrupted`: it is not recorded as finished."""
    spent, start = _spent_seconds(run_dir), time.time()
    _write_json(run_dir / STATE, {"seconds": spent, "running_since": start})
    result = train_adapter(cfg, run_dir)
    spent += time.time() - start
    _write_json(run_dir / STATE, {"seconds": spent, "running_since": None})
    if result.get("signal") is not None:
        raise Interrupted(result["signal"], f"sweep variant {name!r}")
    return result, spent


def _entry(result: dict, run_dir: Path, overrides: Mapping, budget: dict, seconds: float):
    """A variant's entry of the sweep file."""
    adapter, best = load_adapter(run_dir / BEST)
    prefix = "val/rmse_"
    return {
        "overrides": dict(overrides),
        "adapter": best["adapter_config"],
        "val_rmse": {k[len(prefix) :]: v for k, v in result.items() if k.startswith(prefix)},
        "best_step": result.get("step"),
        "steps": int(load_checkpoint(run_dir / LATEST)["step"]),
        "wall_clock_s": seconds,
        "params": sum(p.numel() for p in adapter.module.parameters()),
        "stopped": result["stopped"],
        "budget": budget,
        "run_dir": str(run_dir),
    }


def _body_errors(run_dir: Path, dataset: str) -> dict:
    """The best checkpoint's errors on the validation split, body by body."""
    return checkpoint_body_errors(run_dir / BEST, dataset_paths(dataset)[0], stride=BODY_STRIDE)


def _protocol(base_cfg: dict, budget: dict) -> dict:
    paths = dataset_paths(base_cfg["dataset"])
    if len(paths) != 1:
        raise ValueError(
            f"dataset={paths}: a sweep compares variants on one dataset; give one directory"
        )
    card_path = Path(paths[0]) / CARD
    card = json.loads(card_path.read_text())
    train = {k: v for k, v in base_cfg["train"].items() if k not in BUDGET}
    return {
        "dataset": str(base_cfg["dataset"]),
        "dataset_card_sha256": file_sha256(card_path),
        "dataset_counts": card["counts"],
        "base_policy": card["base_policy"],
        "budget": budget,
        "seed": base_cfg["seed"],
        "train": train,
        "commit": git_commit(),
    }


def run_sweep(
    base_cfg: dict,
    variants: Mapping[str, Mapping[str, Any]],
    out_dir: str | Path,
    budget: Mapping[str, Any],
    name: str = "sweep",
) -> dict:
    """Train one adapter per variant (``{variant: adapter overrides}``) on ``base_cfg``'s
    dataset and seed with the same ``budget`` (``max_steps``, ``max_minutes``); write and
    return ``<out_dir>/<name>.json``'s content. Finished variants are not trained again."""
    out_dir = Path(out_dir)
    budget = _check_budget(budget)
    cfgs = {v: _variant_config(base_cfg, v, o, budget) for v, o in variants.items()}
    data = {"sweep": name, "protocol": _protocol(base_cfg, budget), "variants": {}}
    path = out_dir / f"{name}.json"
    out_dir.mkdir(parents=True, exist_ok=True)
    for variant in (bar := tqdm(cfgs, desc=f"sweep {name}", unit="variant")):
        bar.set_postfix(variant=variant, refresh=True)
        run_dir = out_dir / "runs" / variant
        run_dir.mkdir(parents=True, exist_ok=True)
        _check_run_dir(run_dir, cfgs[variant])
        entry = _read_json(run_dir / RESULT)
        if entry is None or entry.get("budget") != budget:
            result, seconds = _train_variant(cfgs[variant], run_dir, variant)
            entry = _entry(result, run_dir, variants[variant], budget, seconds)
            _write_json(run_dir / RESULT, entry)
        if "body_errors" not in entry and cfgs[variant]["adapter"]["representation"] == "explicit":
            entry["body_errors"] = _body_errors(run_dir, base_cfg["dataset"])
            _write_json(run_dir / RESULT, entry)
        data["variants"][variant] = entry
        stopped = {e["stopped"] for e in data["variants"].values()}
        data["binding"] = sorted(stopped)
        _write_json(path, data)
    return data


def run_named_sweep(base_cfg: dict, name: str, out_dir: str | Path, budget: Mapping) -> dict:
    """:func:`run_sweep` over the variants of :data:`SWEEPS` ``[name]``."""
    return run_sweep(base_cfg, sweep_variants(name), out_dir, budget, name=name)
