"""``experiment=identification``: the paper's Table I (four temporal encoders) and its window
figure (RMSE against T = 5 ... 100), each variant trained on the same data, seed and budget.

Its settings (``configs/experiment/identification.yaml``) are checked before any work. The
dataset is collected first (``collect``: overrides of ``configs/collect.yaml``); a finished
one is reused, a stopped one continued, one made with other settings refused. Each table is
then :func:`embodyrl.training.adapter_sweep.run_named_sweep` on ``train`` (overrides of
``configs/adapter_sweep.yaml``) into the experiment's folder: finished variants are kept, so
the same command resumes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from embodyrl.config_utils import refuse_experiment_value as refuse
from embodyrl.config_utils import spec_at_size
from embodyrl.training.adapter_sl import BUDGET
from embodyrl.training.adapter_sweep import SWEEPS, run_named_sweep
from embodyrl.training.pipeline import collect_runner, hydra_compose

__all__ = ["KIND", "IdentificationConfig", "identification_config", "run_identification"]

KIND = "identification"
DATASET_IN_OUT_DIR = "dataset"  # ``dataset: null`` collects into <out_dir>/dataset


def _strings(key: str, value: Any) -> None:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        refuse(key, value, "a list of Hydra override strings")


@dataclass
class IdentificationConfig:
    """The identification experiment (see the module docstring)."""

    kind: str = KIND
    dataset: str | None = None
    collect: list[str] = field(default_factory=list)
    train: list[str] = field(default_factory=list)
    tables: list[str] = field(default_factory=lambda: list(SWEEPS))
    budget: dict[str, Any] = field(default_factory=lambda: {"max_steps": 2000})
    seed: int = 0  # the adapters' training seed (the collection keeps collect.yaml's)

    def __post_init__(self) -> None:
        if self.kind != KIND:
            refuse("kind", self.kind, repr(KIND))
        if self.dataset is not None and not (isinstance(self.dataset, str) and self.dataset):
            refuse("dataset", self.dataset, "null (<out_dir>/dataset) or a dataset folder")
        _strings("collect", self.collect)
        _strings("train", self.train)
        bad = "out_dir=, dataset= and seed= are set by the experiment"
        for key, given in (("collect", self.collect), ("train", self.train)):
            for item in given:
                if item.lstrip("+~").split("=")[0] in ("out_dir", "dataset", "seed"):
                    refuse(key, item, f"other overrides ({bad})")
        tables = self.tables
        if not isinstance(tables, list) or not tables or any(t not in SWEEPS for t in tables):
            refuse("tables", tables, f"a non-empty list of {sorted(SWEEPS)}")
        if not isinstance(self.budget, Mapping) or set(self.budget) - set(BUDGET):
            refuse("budget", self.budget, f"a mapping with keys among {list(BUDGET)}")
        if all(self.budget.get(k) is None for k in BUDGET):
            refuse("budget", self.budget, "max_steps or max_minutes: every variant gets the same")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            refuse("seed", self.seed, "an integer >= 0")
        for key, value in self.budget.items():
            ok = value is None or (
                isinstance(value, int | float) and not isinstance(value, bool) and value > 0
            )
            if not ok:
                refuse(f"budget.{key}", value, "null or a number > 0")

    def dataset_dir(self, out_dir: str | Path) -> Path:
        """Where the dataset is (or is collected): ``dataset``, else ``<out_dir>/dataset``."""
        return Path(self.dataset) if self.dataset else Path(out_dir) / DATASET_IN_OUT_DIR


def identification_config(
    spec: Mapping[str, Any], size: str = "full", common: Mapping[str, Any] | None = None
) -> IdentificationConfig:
    """The checked config of an experiment file's contents at ``size`` (``smoke``: its
    ``smoke:`` overrides); of ``experiment=all``'s ``common`` keys it takes ``seed`` (the
    others set up evaluations). Both recipes' configs are composed once, so a bad override
    is refused before any work."""
    spec = spec_at_size(spec, size, IdentificationConfig)
    if common and "seed" in common:
        spec["seed"] = common["seed"]
    cfg = IdentificationConfig(**spec)
    _composes("experiment.collect", cfg.collect, "collect", [*cfg.collect, "out_dir=checked"])
    _composes("experiment.train", cfg.train, "adapter_sweep", _train_overrides(cfg, "checked"))
    return cfg


def _composes(key: str, value: list[str], recipe: str, overrides: list[str]) -> None:
    """Compose ``recipe`` with ``overrides``; an override it refuses is a ValueError naming
    the experiment key and its value."""
    from hydra.errors import HydraException

    try:
        hydra_compose(recipe, overrides)
    except HydraException as e:
        raise ValueError(f"{key}={value!r}: recipes/{recipe}.py refuses it: {e}") from None


def _train_overrides(cfg: IdentificationConfig, dataset: str | Path) -> list[str]:
    return [*cfg.train, f"seed={cfg.seed}", f"dataset={dataset}"]


def run_identification(cfg: IdentificationConfig, out_dir: str | Path) -> dict[str, Any]:
    """Collect (or reuse) the dataset, then train every table's variants on it; returns
    ``{"dataset": path, "tables": {table: sweep file content}}`` (each table also written to
    ``<out_dir>/<table>.json``)."""
    out_dir = Path(out_dir)
    dataset = cfg.dataset_dir(out_dir)
    collect = hydra_compose("collect", [*cfg.collect, f"out_dir={dataset}"])
    print(f"dataset {dataset}: collecting what is not yet there")
    if not collect_runner(collect, dataset):
        raise RuntimeError(f"collection into {dataset} did not finish; rerun to continue it")
    base = hydra_compose("adapter_sweep", _train_overrides(cfg, dataset))
    for key in ("sweep", "out_dir", "budget"):
        base.pop(key)
    torch.set_num_threads(int(base.get("threads") or 1))
    budget = {k: cfg.budget.get(k) for k in BUDGET}
    tables = {t: run_named_sweep(base, t, out_dir, budget) for t in cfg.tables}
    return {"dataset": str(dataset), "tables": tables}
