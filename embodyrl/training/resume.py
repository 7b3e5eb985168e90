"""Resume a run from its checkpoint's config: which settings may change, and where it lives.

A resumed run continues the run it was saved from, so its config is the checkpoint's. Only
``RESUMABLE_KEYS`` (how long to go on, how many threads, where logs go, how often to save)
may differ; any other difference is refused with both values before anything is built.
A resume writes into the run's own folder, so it is refused for anything under an
``artifacts/`` folder (shipped models) and for a checkpoint that is not a training checkpoint
(no optimiser state): both point to ``init_from=``, which starts a new run from the weights.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "RESUMABLE_KEYS",
    "check_resumable",
    "check_resume_config",
    "config_for_resume",
    "flatten",
    "run_dir_for_resume",
]

RESUMABLE_KEYS = frozenset(
    {
        "resume",
        "total_frames",
        "max_minutes",
        "stop_at_criteria",
        "threads",
        "logging.wandb_mode",
        "checkpoint.every",
        "checkpoint.keep_last",
    }
)

# What the run started from: history kept in the checkpoint, not a setting of its future.
_HISTORY_KEYS = frozenset({"init_from"})


def flatten(cfg: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"ppo": {"lr": 1}}`` -> ``{"ppo.lr": 1}`` (empty mappings stay as ``{}`` leaves)."""
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def in_artifacts(path: str | Path) -> bool:
    """Whether ``path`` lies under a folder named ``artifacts`` (shipped, committed models)."""
    return "artifacts" in Path(path).resolve().parts[:-1]


def check_resumable(
    path: str | Path, state: Mapping[str, Any] | None = None, *, needs: tuple = ("optimizer",)
) -> None:
    """Refuse ``resume=path`` when it lies under ``artifacts/`` or when its checkpoint
    ``state`` lacks any of ``needs`` (an inference checkpoint: weights only); both errors
    point to ``init_from=``."""
    hint = f"start a new run from its weights with init_from={path} instead"
    if in_artifacts(path):
        raise ValueError(
            f"resume={path} lies in an artifacts/ folder: a resume writes its logs and "
            f"checkpoints into the run's folder, and shipped models are never written to; {hint}"
        )
    missing = [k for k in needs if state is not None and k not in state]
    if missing:
        raise ValueError(
            f"resume={path} is not a training checkpoint (it has no {', '.join(missing)} "
            f"state: an inference checkpoint cannot continue a run); {hint}"
        )


def check_resume_config(
    saved: Mapping[str, Any],
    requested: Mapping[str, Any],
    resumable: frozenset[str] = RESUMABLE_KEYS,
) -> None:
    """Raise when ``requested`` differs from the checkpoint's ``saved`` config anywhere but
    in ``resumable``; the message names the key and both values."""
    old, new = flatten(saved), flatten(requested)
    for key in sorted(set(old) | set(new)):
        if key in resumable or key in _HISTORY_KEYS or key.startswith("hydra."):
            continue
        if old.get(key) != new.get(key):
            raise ValueError(
                f"resume: {key}={new.get(key)!r} differs from the run's {key}={old.get(key)!r} "
                "(a resumed run keeps its config; drop the override, or start a new run with "
                f"init_from=<checkpoint>). Only these may change on resume: "
                f"{', '.join(sorted(resumable - {'resume'}))}"
            )


def run_dir_for_resume(checkpoint: str | Path) -> Path:
    """The run directory a checkpoint belongs to (``<run_dir>/checkpoints/<file>.pt``); a
    checkpoint under ``artifacts/`` is refused (:func:`check_resumable`)."""
    path = Path(checkpoint)
    check_resumable(path)
    if not path.is_file():
        raise FileNotFoundError(f"resume checkpoint {str(path)!r} does not exist")
    parent = path.resolve().parent
    return parent.parent if parent.name == "checkpoints" else parent


def _subtree(cfg: Mapping[str, Any], dotted: str) -> tuple[bool, Any]:
    node: Any = cfg
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False, None
        node = node[part]
    return True, node


def _assign(cfg: dict, dotted: str, value: Any) -> None:
    *parents, leaf = dotted.split(".")
    for part in parents:
        cfg = cfg.setdefault(part, {})
    cfg[leaf] = value


def config_for_resume(
    requested: Mapping[str, Any],
    saved: Mapping[str, Any],
    overrides: list[str],
    resumable: frozenset[str] = RESUMABLE_KEYS,
) -> dict:
    """The config of a resumed run: the checkpoint's ``saved`` config, with the command-line
    ``overrides`` (Hydra strings, ``requested`` is their composed result) applied where they
    are in ``RESUMABLE_KEYS``. Any other override must leave the value as the run has it
    (``preset=<the run's preset>`` is fine), or it is refused naming the key and both values.
    """
    out = copy.deepcopy(dict(saved))
    for override in overrides:
        key = override.lstrip("+~").split("=", 1)[0]
        if key.startswith("hydra."):
            continue
        found, value = _subtree(requested, key)
        if key in resumable:
            _assign(out, key, copy.deepcopy(value))
        elif found:
            check_resume_config({key: _subtree(saved, key)[1]}, {key: value}, resumable)
        else:  # a config group (preset=...) or a deletion: it must change nothing
            check_resume_config(saved, requested, resumable)
    out["resume"], out["init_from"] = requested["resume"], None  # init_from: in the checkpoint
    return out
