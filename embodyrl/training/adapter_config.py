"""The config of an adapter-training run (``configs/adapter_sl.yaml``), checked before any
work, and the config of a resumed one.

:func:`check_config` names the key, the value and what is allowed for every bad value (and,
from the recipe, every unknown top-level key). :func:`resume_config` is ``resume=<run dir>``:
the run's own config from its ``latest.pt`` (budget included), with only
:data:`RESUMABLE` keys taken from the command line; a folder without a checkpoint, a file, or
anything under ``artifacts/`` is refused.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from embodyrl.checkpoint import LATEST, load_checkpoint
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.data.targets import LOSSES
from embodyrl.modules.adapters import AdapterConfig
from embodyrl.training.config import LoggingConfig, _fail, check_int
from embodyrl.training.resume import check_resumable, config_for_resume

__all__ = [
    "RESUMABLE",
    "TOP_KEYS",
    "AdapterTrainConfig",
    "check_config",
    "resume_config",
]

LR_SCHEDULES = ("constant", "cosine")
#: The top-level keys of ``configs/adapter_sl.yaml``.
TOP_KEYS = ("seed", "run_name", "dataset", "base_policy", "resume", "init_from", "threads",
            "verify", "adapter", "train", "logging")  # fmt: skip
#: What a resumed run may take from the command line (how much longer, how, where to log).
RESUMABLE = frozenset(
    {"resume", "train.max_steps", "train.max_minutes", "threads", "verify", "logging.wandb_mode"}
)


@dataclass
class AdapterTrainConfig:
    """The ``train:`` section of ``configs/adapter_sl.yaml``."""

    batch_size: int = 128
    lr: float = 1.0e-3
    weight_decay: float = 0.0
    max_grad_norm: float = 1.0
    max_steps: int = 20000
    max_minutes: float | None = None  # stop (and checkpoint) after this much training, all sessions
    eval_every: int = 250  # steps between validations (and checkpoints)
    val_windows: int | None = 8192  # evenly spaced over the validation split; None: all
    patience: int = 10  # validations without a new best before stopping
    stats_windows: int = 16384  # training windows the target normalisers come from
    device: str = "cpu"  # where the adapter and its batches live: cpu, cuda or cuda:K
    lr_schedule: str = "constant"  # constant | cosine (from lr to min_lr over max_steps)
    min_lr: float = 0.0  # cosine: the rate at max_steps
    loss: str = "mse"  # mse | l1 (embodyrl.data.targets.LOSSES)

    def lr_at(self, step: int) -> float:
        """The learning rate of step ``step`` (0-based) under ``lr_schedule``."""
        if self.lr_schedule == "constant":
            return self.lr
        done = min(step / self.max_steps, 1.0)
        return self.min_lr + 0.5 * (self.lr - self.min_lr) * (1.0 + math.cos(math.pi * done))

    def __post_init__(self) -> None:
        if not isinstance(self.device, str) or not re.fullmatch(r"cpu|cuda(:\d+)?", self.device):
            raise ValueError(f"train.device must be cpu, cuda or cuda:K, got {self.device!r}")
        for name in ("batch_size", "max_steps", "eval_every", "patience", "stats_windows"):
            value = getattr(self, name)
            if not _is_int(value) or value < 1:
                raise ValueError(f"train.{name} must be an integer >= 1, got {value!r}")
        if self.val_windows is not None and (not _is_int(self.val_windows) or self.val_windows < 1):
            raise ValueError(f"train.val_windows must be >= 1 or null, got {self.val_windows!r}")
        if self.max_minutes is not None and not (
            _is_real(self.max_minutes) and self.max_minutes > 0
        ):
            raise ValueError(f"train.max_minutes must be > 0 or null, got {self.max_minutes!r}")
        for name in ("lr", "weight_decay"):
            value = getattr(self, name)
            if not _is_real(value) or value < 0:
                raise ValueError(f"train.{name} must be >= 0, got {value!r}")
        if not (_is_real(self.max_grad_norm) and self.max_grad_norm > 0):
            raise ValueError(f"train.max_grad_norm must be > 0, got {self.max_grad_norm!r}")
        if self.loss not in LOSSES:
            raise ValueError(f"train.loss must be one of {list(LOSSES)}, got {self.loss!r}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(
                f"train.lr_schedule must be one of {list(LR_SCHEDULES)}, got {self.lr_schedule!r}"
            )
        if not (_is_real(self.min_lr) and 0 <= self.min_lr <= self.lr):
            raise ValueError(f"train.min_lr must be in [0, train.lr], got {self.min_lr!r}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_real(value: Any) -> bool:
    """A finite number (not a bool, not a string such as ``lr=abc``)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _optional_path(key: str, value: Any) -> None:
    if value is not None and (not isinstance(value, str) or not value):
        _fail(key, value, "a path (a non-empty string) or null")


def check_config(cfg: Mapping[str, Any], *, unknown_keys: bool = True) -> None:
    """Every value of a run config, before any work (``unknown_keys``: also refuse top-level
    keys that are not :data:`TOP_KEYS`, e.g. ``+bogus=1``)."""
    if unknown_keys:
        unknown = sorted(set(cfg) - set(TOP_KEYS))
        if unknown:
            given = ", ".join(f"{k}={cfg[k]!r}" for k in unknown)
            raise ValueError(f"unknown config keys {unknown} ({given}); allowed: {list(TOP_KEYS)}")
    check_int("seed", cfg.get("seed"), 0)
    check_int("threads", cfg.get("threads"), 1, optional=True)
    if not isinstance(cfg.get("verify", True), bool):
        _fail("verify", cfg["verify"], "true or false")
    dataset = cfg.get("dataset")
    paths = [dataset] if isinstance(dataset, str) else dataset
    if not isinstance(paths, list) or not paths or not all(isinstance(p, str) and p for p in paths):
        _fail("dataset", dataset, "a dataset directory or a non-empty list of them")
    for key in ("base_policy", "resume", "init_from"):
        _optional_path(key, cfg.get(key))
    if cfg.get("resume") and cfg.get("init_from"):
        _fail("init_from", cfg["init_from"], "null when resume is given")
    if not isinstance(cfg.get("adapter"), Mapping):
        _fail("adapter", cfg.get("adapter"), "a mapping of AdapterConfig fields")
    dataclass_from_dict(AdapterConfig, cfg["adapter"], "adapter")  # before the data is read
    dataclass_from_dict(AdapterTrainConfig, cfg.get("train"), "train")
    dataclass_from_dict(LoggingConfig, cfg.get("logging"), "logging")


def resume_config(requested: Mapping[str, Any], overrides: list[str]) -> dict:
    """The config of ``resume=<run dir>`` (see the module docstring); ``requested`` is the
    composed command-line config, ``overrides`` its Hydra override strings."""
    resume = requested["resume"]
    run_dir = Path(resume)
    check_resumable(run_dir)
    if run_dir.is_file():
        raise ValueError(
            f"resume={resume} is a file: resume takes a run folder (the one holding latest.pt); "
            f"to start a new run from an adapter checkpoint's weights use init_from={resume}"
        )
    if not run_dir.is_dir():
        raise FileNotFoundError(f"resume={resume}: no such run folder; nothing to resume")
    if not (run_dir / LATEST).is_file():
        raise FileNotFoundError(
            f"resume={resume}: the folder holds no checkpoint ({LATEST}), so there is nothing "
            "to resume (a run killed before its first checkpoint); start a new run without "
            "resume="
        )
    state = load_checkpoint(run_dir / LATEST)
    check_resumable(run_dir / LATEST, state, needs=("optimizer", "generator", "config"))
    saved = state["config"]
    out = config_for_resume(requested, saved, overrides, resumable=RESUMABLE)
    out["init_from"] = saved.get("init_from")  # history: how the run started
    return out
