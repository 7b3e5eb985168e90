"""Fixed embodiments for evaluation: every term nominal except the values asked for.

``fixed_embodiment(joint_limit_scale={"FR": 0.3})`` is the paper's hardware condition with
the front-right leg's joint ranges at 0.3; ``fixed_embodiment(trunk_mass_offset=5.0)`` the
5 kg payload. Values may be per env, so one batched env can hold a whole grid
(:func:`embodiment_grid`).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from typing import Any

from embodyrl.embodiment.terms import LEG_NAMES, Term, check_name, default_terms, validate_term


def fixed_embodiment(**values: Any) -> dict[str, Term]:
    """Terms for :class:`EmbodimentRandomization`: all off, except ``values`` fixed.

    Each value is a term value (a number, one per slot, one row per env, or a
    ``{leg: value}`` dict for ``joint_limit_scale``). Pushes, initial orientation and every
    term not named stay off (nominal).
    """
    terms = {k: dataclasses.replace(t, enabled=False) for k, t in default_terms().items()}
    for name, value in values.items():
        check_name(name)
        if value is None:
            continue
        terms[name] = validate_term(
            name, dataclasses.replace(terms[name], enabled=True, fixed=value)
        )
    return terms


def embodiment_grid(
    joint_limit_scale: Sequence[float] | None = None,
    trunk_mass_offset: Sequence[float] | None = None,
    *,
    legs: Sequence[str] | str = ("FR",),
    repeats: int = 1,
) -> dict[str, Any]:
    """Per-env values spanning the cartesian grid of the given axes, for
    ``fixed_embodiment(**grid)``.

    Env ``i`` holds grid point ``i // repeats``; the number of envs is the grid size times
    ``repeats``. ``legs`` are the legs the joint-limit scale applies to ("all" for every leg).
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    legs = LEG_NAMES if legs == "all" else tuple([legs] if isinstance(legs, str) else legs)
    for leg in legs:
        if leg not in LEG_NAMES:
            raise ValueError(f"unknown leg {leg!r}; legs: {list(LEG_NAMES)}")
    axes = {
        k: [float(x) for x in v]
        for k, v in (
            ("joint_limit_scale", joint_limit_scale),
            ("trunk_mass_offset", trunk_mass_offset),
        )
        if v is not None
    }
    if not axes or any(not v for v in axes.values()):
        raise ValueError("embodiment_grid needs at least one non-empty axis")
    points = [p for p in itertools.product(*axes.values()) for _ in range(repeats)]
    columns = dict(zip(axes, zip(*points, strict=True), strict=True))
    grid: dict[str, Any] = {}
    if "joint_limit_scale" in columns:
        grid["joint_limit_scale"] = {leg: list(columns["joint_limit_scale"]) for leg in legs}
    if "trunk_mass_offset" in columns:
        grid["trunk_mass_offset"] = list(columns["trunk_mass_offset"])
    return grid


def grid_size(grid: dict[str, Any]) -> int:
    """Number of envs a grid from :func:`embodiment_grid` needs."""
    first = next(iter(grid.values()))
    return len(next(iter(first.values())) if isinstance(first, dict) else first)


__all__ = ["embodiment_grid", "fixed_embodiment", "grid_size"]
