"""An experiment's settings (``configs/experiment/<name>.yaml``), checked before any work.

Models: ``no_adaptation`` (the base policy told the canonical Go2), ``explicit`` / ``latent``
(the adaptive policy with that adapter), ``oracle`` (told the truth in the adapter's columns,
canonical values elsewhere, ``descriptions=[adaptable]``; docs/evaluation.md says why),
``oracle_all`` (told every true value) and ``implicit`` (the implicit end-to-end policy of
``implicit: <zoo name or checkpoint>``, e.g. ``+experiment.implicit=<run>/checkpoints/latest.pt``;
without one it is reported as not trained). ``size: smoke`` applies the file's ``smoke:``
overrides (tiny trials and steps).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from embodyrl.config_utils import dataclass_from_dict, refuse_experiment_value, spec_at_size
from embodyrl.tasks.band import EvaluationBand

KINDS = ("sweeps", "abrupt", "hardware", "gaits")
MODELS = ("no_adaptation", "explicit", "latent", "oracle", "oracle_all", "implicit")
NOT_TRAINED = ("implicit",)
"""Models reported as not trained unless the experiment names their checkpoint."""
LABELS = {
    "no_adaptation": "No Adaptation",
    "explicit": "Explicit",
    "latent": "Latent",
    "oracle": "Oracle",
    "oracle_all": "Oracle (all)",
    "implicit": "Implicit",
}
#: The description probe each non-adaptive model is (:mod:`embodyrl.eval.descriptions`).
DESCRIPTION = {"no_adaptation": "nominal", "oracle": "adaptable", "oracle_all": "true"}
SWEEP_AXES = ("fr_leg", "all_legs", "trunk_mass")


@dataclass
class ExperimentConfig:
    """One experiment (see the module docstring)."""

    kind: str
    models: list[str] = field(default_factory=lambda: list(MODELS))
    policy: str = "base_policy"
    adapters: dict[str, str] = field(
        default_factory=lambda: {"explicit": "adapter_explicit", "latent": "adapter_latent"}
    )
    trials: int = 32
    num_steps: int | None = None
    seed: int = 2027
    band: dict[str, Any] | None = field(default_factory=dict)
    command: dict[str, float] = field(default_factory=lambda: {"vx": 0.5})
    sweeps: dict[str, list[float]] = field(default_factory=dict)
    conditions: list[Any] = field(default_factory=list)
    change_at_s: float | None = None
    implicit: str | None = None

    def __post_init__(self) -> None:
        _check("kind", self.kind, self.kind in KINDS, f"one of {list(KINDS)}")
        _check("models", self.models, isinstance(self.models, list) and self.models, "a list")
        for m in self.models:
            _check("models", m, m in MODELS, f"a list of {list(MODELS)}")
        for m in ("explicit", "latent"):
            if m in self.models:
                _check(
                    f"adapters.{m}",
                    self.adapters.get(m),
                    bool(self.adapters.get(m)),
                    "a zoo name or file",
                )
        _check(
            "implicit",
            self.implicit,
            self.implicit is None or (isinstance(self.implicit, str) and self.implicit),
            "null or a zoo name or checkpoint of the implicit policy",
        )
        for key in ("trials", "seed"):
            v = getattr(self, key)
            _check(
                key,
                v,
                isinstance(v, int)
                and not isinstance(v, bool)
                and v >= (1 if key == "trials" else 0),
                "an integer >= 1" if key == "trials" else "an integer >= 0",
            )
        n = self.num_steps
        _check(
            "num_steps",
            n,
            n is None or (isinstance(n, int) and not isinstance(n, bool) and n >= 2),
            "null or an integer >= 2",
        )
        if self.kind == "sweeps":
            _check(
                "sweeps",
                self.sweeps,
                isinstance(self.sweeps, Mapping) and self.sweeps,
                f"a mapping of {list(SWEEP_AXES)} to values",
            )
            for axis, values in self.sweeps.items():
                _check("sweeps", axis, axis in SWEEP_AXES, f"keys among {list(SWEEP_AXES)}")
                ok = (
                    isinstance(values, list)
                    and values
                    and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
                )
                _check(f"sweeps.{axis}", values, ok, "a non-empty list of numbers")
        else:
            _check(
                "conditions",
                self.conditions,
                isinstance(self.conditions, list) and self.conditions,
                "a non-empty list of set names, condition names or mappings",
            )
        if self.band is not None:
            _check("band", self.band, isinstance(self.band, Mapping), "null or a mapping")
            try:  # unknown keys and bad ranges, named now rather than when the envs are built
                dataclass_from_dict(EvaluationBand, self.band, "experiment.band")
            except (TypeError, ValueError) as e:
                raise ValueError(f"experiment.band={self.band!r} is not allowed: {e}") from None
        c = self.change_at_s
        _check(
            "change_at_s",
            c,
            c is None or (isinstance(c, int | float) and c > 0),
            "null or seconds > 0",
        )


def _check(key: str, value: Any, ok: bool, allowed: str) -> None:
    if not ok:
        refuse_experiment_value(key, value, allowed)


def experiment_config(spec: Mapping[str, Any], size: str = "full") -> ExperimentConfig:
    """The checked config of a mapping (an experiment file's contents), at ``size``."""
    spec = spec_at_size(spec, size, ExperimentConfig)
    if "kind" not in spec:
        raise ValueError(f"experiment.kind is missing: use one of {list(KINDS)}")
    return ExperimentConfig(**spec)


__all__ = [
    "DESCRIPTION",
    "KINDS",
    "LABELS",
    "MODELS",
    "NOT_TRAINED",
    "ExperimentConfig",
    "experiment_config",
]
