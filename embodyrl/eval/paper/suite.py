"""``experiment=all``: every experiment of ``configs/experiment/`` at one size, in one command.

``configs/experiment/all.yaml`` lists the experiments (``experiments: [...]``); each runs from
its own file, into ``<out_dir>/<experiment>``, after every one of them has been checked.
Other keys given to ``all`` (``+experiment.implicit=...``, ``+experiment.seed=...``) go to each.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import yaml

from embodyrl.eval.paper.config import ExperimentConfig, experiment_config
from embodyrl.eval.paper.run import experiment_conditions
from embodyrl.paths import config_dir

ALL = "all"


def experiment_file(name: str) -> dict[str, Any]:
    """The contents of ``configs/experiment/<name>.yaml`` (a ``ValueError`` naming the ones
    there when it does not exist)."""
    folder = config_dir() / "experiment"
    path = folder / f"{name}.yaml"
    if name == ALL or not path.is_file():
        known = sorted(p.stem for p in folder.glob("*.yaml") if p.stem != ALL)
        raise ValueError(f"experiment {name!r} is not one of {known}")
    return yaml.safe_load(path.read_text()) or {}


def planned(
    name: str, spec: Mapping[str, Any], size: str
) -> dict[str, tuple[dict, ExperimentConfig]]:
    """``{experiment: (its spec, its checked config)}``: ``spec`` itself, or for ``all`` each
    experiment it lists; every config and condition is checked before anything runs."""
    if name == ALL:
        names = spec.get("experiments")
        if not isinstance(names, list) or not names:
            raise ValueError(f"experiment=all: experiments={names!r}; use a list of experiments")
        common = {k: v for k, v in spec.items() if k != "experiments"}
        specs = {n: {**experiment_file(n), **common} for n in names}
    else:
        specs = {name: dict(spec)}
    plan = {n: (s, experiment_config(s, size)) for n, s in specs.items()}
    for _, exp in plan.values():
        experiment_conditions(exp)
    return plan


__all__ = ["ALL", "experiment_file", "planned"]
