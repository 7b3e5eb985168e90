"""Criteria that belong to a condition set: ``criteria:`` beside ``conditions:`` in its YAML.

``configs/conditions/nominal_commands.yaml`` holds the walking criteria, the one definition
of "the nominal Go2 walks" that training stops on and the honest evaluation checks::

    criteria:
      nominal_forward: {survival: ">= 0.95", vx: ">= 0.25"}

Rules are ``"<op> <threshold>"`` strings (checked by ``embodyrl.eval.conditions``). A set may
name another set instead (``criteria: nominal_commands``: the nominal card checks the walking
criteria without a second copy of them).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import yaml

from embodyrl.tasks.conditions import CONDITIONS_DIR

__all__ = ["WALKING", "named_criteria", "set_criteria"]

WALKING = "nominal_commands"
"""The condition set whose criteria are the walking criteria."""


def set_criteria(name: str, directory: str | Path = CONDITIONS_DIR) -> dict[str, dict[str, str]]:
    """``{condition: {metric: rule}}`` of the condition set ``name`` (its file's
    ``criteria:``); raises naming the set and the sets that have criteria."""
    directory = Path(directory)
    files = {p.stem: p for p in sorted(directory.glob("*.yaml"))}
    with_criteria = sorted(
        stem for stem, p in files.items() if "criteria" in (yaml.safe_load(p.read_text()) or {})
    )
    path = files.get(name) if isinstance(name, str) else None
    criteria = (yaml.safe_load(path.read_text()) or {}).get("criteria") if path else None
    if isinstance(criteria, str) and criteria in files:  # ``criteria: <set>``: that set's
        path = files[criteria]  # one step only: the named set holds the rules themselves
        criteria = (yaml.safe_load(path.read_text()) or {}).get("criteria")
    if not isinstance(criteria, Mapping) or not criteria:
        raise ValueError(
            f"condition set {name!r} has no criteria; sets with criteria: {with_criteria}"
        )
    out = {}
    for cond, rules in criteria.items():
        if not isinstance(rules, Mapping) or not rules:
            raise ValueError(
                f"{path}: criteria.{cond}={rules!r} must map metric names to rules like '>= 0.9'"
            )
        out[str(cond)] = {str(m): r for m, r in rules.items()}
    return out


def named_criteria(criteria: Mapping | str | None) -> Mapping | None:
    """``criteria`` as ``{condition: {metric: rule}}``: a condition set's name (e.g.
    ``criteria=nominal_commands``, the walking criteria) gives that set's criteria."""
    return set_criteria(criteria) if isinstance(criteria, str) else criteria
