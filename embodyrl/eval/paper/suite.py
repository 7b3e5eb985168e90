"""``experiment=all``: every experiment of ``configs/experiment/`` at one size, in one command.

``configs/experiment/all.yaml`` lists the experiments (``experiments: [...]``); each runs from
its own file, into ``<out_dir>/<experiment>``, after every one of them has been checked.
Other keys given to ``all`` (``+experiment.implicit=...``, ``+experiment.seed=...``) go to each.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import yaml

from embodyrl.eval.paper.config import experiment_config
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
    name: str,
    spec: Mapping[str, Any],
    size: str,
    other_kinds: Mapping[str, Callable[[Mapping, str, Mapping], Any]] | None = None,
) -> dict[str, tuple[dict, Any]]:
    """``{experiment: (its spec, its checked config)}``: ``spec`` itself, or for ``all`` each
    experiment it lists; every config and condition is checked before anything runs.
    ``other_kinds`` checks the kinds this package does not run (``{kind: checker(spec, size,
    common keys of all)}``, e.g. the identification experiment, which trains adapters)."""
    if name == ALL:
        names = spec.get("experiments")
        if not isinstance(names, list) or not names:
            raise ValueError(f"experiment=all: experiments={names!r}; use a list of experiments")
        common = {k: v for k, v in spec.items() if k != "experiments"}
        files, changed = {n: experiment_file(n) for n in names}, {}
    else:
        common, files, changed = {}, {name: dict(spec)}, _changed(name, spec)
    others = dict(other_kinds or {})
    plan = {}
    for n, file in files.items():
        given, checker = {**file, **common}, others.get(file.get("kind"))
        if checker:  # it takes from ``all``'s common keys what applies to it
            plan[n] = (given, checker(_at_size(file, size, changed), size, common))
        else:
            plan[n] = (given, experiment_config(_at_size(given, size, changed | common), size))
            experiment_conditions(plan[n][1])
    return plan


def _changed(name: str, spec: Mapping[str, Any]) -> dict[str, Any]:
    """The top-level keys of ``spec`` that differ from its experiment file (the command
    line's ``experiment.<key>=``); all of them for a spec that is no file's."""
    try:
        file = experiment_file(name)
    except ValueError:
        return {k: v for k, v in spec.items() if k != "smoke"}
    return {k: v for k, v in spec.items() if k != "smoke" and file.get(k) != v}


def _at_size(spec: Mapping[str, Any], size: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """``spec`` with its ``smoke:`` overrides applied at ``size=smoke``, under the keys the
    user ``given`` (``size=smoke experiment.trials=4`` runs 4 trials)."""
    if size != "smoke":
        return dict(spec)
    rest = {k: v for k, v in spec.items() if k != "smoke"}
    return {**rest, **(spec.get("smoke") or {}), **given}


__all__ = ["ALL", "experiment_file", "planned"]
