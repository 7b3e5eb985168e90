"""Evaluation conditions as configuration: a fixed embodiment plus a velocity command.

A condition is written as a mapping, in a YAML file of ``configs/conditions/`` or inline on a
command line::

    {name: rl_locked, joint_limit_scale: {RL: 0.0}, command: {vx: 0.4}}

Every key other than ``name``, ``command`` and ``push`` names a randomisation term
(:data:`~embodyrl.embodiment.terms.TERM_NAMES`) and fixes its value for every trial (a number,
one value per slot, or ``{leg: value}`` for ``joint_limit_scale``). ``command`` is
``{vx, vy, yaw_rate}`` (m/s, m/s, rad/s; missing axes are 0), held for the whole episode, or
``random`` for the env's own command distribution. ``push: true`` turns random trunk pushes on.
``change: {at_s: 5.0, joint_limit_scale: {FR: 0.1}}`` changes terms abruptly ``at_s`` seconds
into every episode (:class:`Change`; the physical terms and ``push``, a one-off (vx, vy) kick).

Each YAML file is a *set* named after the file: ``conditions:`` lists definitions (mappings)
and names of conditions defined in another file. :func:`resolve_conditions` expands set names,
condition names and inline mappings into :class:`Condition` objects.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from embodyrl.config_utils import to_plain
from embodyrl.embodiment.schedule import CHANGEABLE_TERMS
from embodyrl.embodiment.terms import STATE_TERMS, fixed_tensor
from embodyrl.paths import config_dir

#: Where the standard condition sets live (one YAML file per set; package data when installed).
CONDITIONS_DIR = config_dir() / "conditions"

_RESERVED = ("name", "command", "push", "change")
_AXES = ("vx", "vy", "yaw_rate")


@dataclass(frozen=True)
class Command:
    """A velocity command held for a whole episode: body-frame vx, vy (m/s), yaw rate (rad/s)."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.vx, self.vy, self.yaw_rate)


@dataclass(frozen=True)
class Change:
    """An abrupt change ``at_s`` seconds into every episode: term name -> value (the units of
    :func:`~embodyrl.embodiment.terms.fixed_tensor`). The control step that starts at
    ``at_s`` is the first to run with it; the body stays changed until the episode ends."""

    at_s: float
    values: dict[str, Any]

    def index(self, dt: float) -> int:
        """The 0-based index of the first control step run with the change (``at_s / dt``)."""
        return int(round(self.at_s / dt))

    def as_config(self) -> dict[str, Any]:
        return {"at_s": self.at_s, **to_plain(self.values)}


@dataclass
class Condition:
    """One evaluation setting.

    Attributes:
        name: how results and the command line refer to it.
        embodiment: term name -> fixed value (see :func:`~embodyrl.embodiment.terms.fixed_tensor`).
        command: the fixed command, or None for random commands from the env's ranges.
        push: random trunk pushes during the episode.
        change: an abrupt mid-episode change, or None.
    """

    name: str
    embodiment: dict[str, Any] = field(default_factory=dict)
    command: Command | None = None
    push: bool = False
    change: Change | None = None

    @property
    def batch_key(self) -> tuple:
        """Conditions with equal keys can share one env batch (same command, pushes and change
        time: metrics split at one step per batch)."""
        key = (None if self.command is None else self.command.as_tuple(), self.push)
        return key if self.change is None else (*key, self.change.at_s)

    def as_config(self) -> dict[str, Any]:
        """The condition as the mapping it is written as (for ``eval.json``)."""
        out: dict[str, Any] = {"name": self.name, **to_plain(self.embodiment)}
        out["command"] = "random" if self.command is None else dataclasses.asdict(self.command)
        if self.push:
            out["push"] = True
        if self.change is not None:
            out["change"] = self.change.as_config()
        return out


def _parse_command(name: str, value: Any) -> Command | None:
    if value == "random":
        return None
    if not isinstance(value, Mapping):
        raise ValueError(
            f"condition {name!r}: command={value!r}; use 'random' or a mapping of {list(_AXES)}"
        )
    unknown = sorted(set(value) - set(_AXES))
    if unknown:
        raise ValueError(
            f"condition {name!r}: unknown command axes {unknown}; known: {list(_AXES)}"
        )
    try:
        return Command(**{k: float(v) for k, v in value.items()})
    except (TypeError, ValueError):
        raise ValueError(
            f"condition {name!r}: command values must be numbers, got {value}"
        ) from None


def _parse_change(name: str, value: Any) -> Change | None:
    if value is None:
        return None
    allowed = f"a mapping with at_s (seconds > 0) and term values of {list(CHANGEABLE_TERMS)}"
    if not isinstance(value, Mapping):
        raise ValueError(f"condition {name!r}: change={value!r} is not allowed; use {allowed}")
    at_s = value.get("at_s")
    if isinstance(at_s, bool) or not isinstance(at_s, int | float) or not at_s > 0:
        raise ValueError(
            f"condition {name!r}: change.at_s={at_s!r} must be a number of seconds > 0"
        )
    values = {k: v for k, v in value.items() if k != "at_s"}
    unknown = sorted(set(values) - set(CHANGEABLE_TERMS))
    if unknown or not values:
        raise ValueError(
            f"condition {name!r}: change keys {unknown or '(none)'} are not allowed; "
            f"give at_s and at least one of {list(CHANGEABLE_TERMS)}"
        )
    for term, v in values.items():
        try:
            fixed_tensor(term, v)
        except (TypeError, ValueError) as e:
            raise ValueError(f"condition {name!r}: change.{term}={v!r}: {e}") from None
    return Change(float(at_s), values)


def parse_condition(spec: Mapping[str, Any]) -> Condition:
    """A :class:`Condition` from its mapping; every bad key or value is a ``ValueError`` that
    names the condition, the key and what is allowed."""
    spec = dict(to_plain(spec))
    name = spec.get("name")
    if not isinstance(name, str) or not name:
        raise ValueError(f"a condition needs a non-empty string 'name', got {spec!r}")
    if "command" not in spec:
        raise ValueError(
            f"condition {name!r} has no 'command'; give {{vx, vy, yaw_rate}} or 'random'"
        )
    unknown = sorted(set(spec) - {*_RESERVED, *STATE_TERMS})
    if unknown:
        raise ValueError(
            f"condition {name!r}: unknown keys {unknown}; allowed: {list(_RESERVED)} and the "
            f"terms {list(STATE_TERMS)}"
        )
    push = spec.get("push", False)
    if not isinstance(push, bool):
        raise ValueError(f"condition {name!r}: push={push!r} must be true or false")
    embodiment = {k: v for k, v in spec.items() if k not in _RESERVED}
    for term, value in embodiment.items():
        try:
            fixed_tensor(term, value)
        except (TypeError, ValueError) as e:
            raise ValueError(f"condition {name!r}: {e}") from None
    command = _parse_command(name, spec["command"])
    return Condition(name, embodiment, command, push, _parse_change(name, spec.get("change")))


def load_library(
    directory: str | Path = CONDITIONS_DIR,
) -> tuple[dict[str, Condition], dict[str, list[str]]]:
    """(every condition defined in ``directory``'s YAML files by name, set name -> its
    condition names). A set may list another set by name: that set's conditions (one step
    only: the named set lists conditions)."""
    directory = Path(directory)
    files = sorted(directory.glob("*.yaml"))
    if not files:
        raise FileNotFoundError(f"no condition sets (*.yaml) in {directory}")
    defined: dict[str, Condition] = {}
    listed: dict[str, list[Any]] = {}
    for path in files:
        entries = (yaml.safe_load(path.read_text()) or {}).get("conditions")
        if not isinstance(entries, list):
            raise ValueError(f"{path}: expected a top-level 'conditions:' list")
        listed[path.stem] = entries
        for entry in entries:
            if isinstance(entry, Mapping):
                cond = parse_condition(entry)
                if cond.name in defined and defined[cond.name] != cond:
                    raise ValueError(
                        f"{path}: condition {cond.name!r} is defined twice, differently"
                    )
                defined[cond.name] = cond

    def names_of(entries: list[Any]) -> list[str]:
        return [e if isinstance(e, str) else e["name"] for e in entries]

    sets = {}
    for set_name, entries in listed.items():
        names = []
        for name in names_of(entries):  # another set's name: its conditions (one step only)
            inner = name not in defined and name != set_name and name in listed
            names += names_of(listed[name]) if inner else [name]
        missing = [n for n in names if n not in defined]
        if missing:
            raise ValueError(f"set {set_name!r} names undefined conditions {missing}")
        sets[set_name] = names
    clash = sorted(set(sets) & set(defined))
    if clash:
        raise ValueError(f"{clash} name both a condition set and a condition in {directory}")
    return defined, sets


def resolve_conditions(
    entries: Iterable[str | Mapping[str, Any]] | str, directory: str | Path = CONDITIONS_DIR
) -> list[Condition]:
    """Set names, condition names and inline mappings -> conditions, in order, each once.

    Raises ``ValueError`` for an unknown name (listing the known sets and conditions) and for
    two different conditions of the same name.
    """
    entries = to_plain(entries)
    if isinstance(entries, str | Mapping):
        entries = [entries]
    defined, sets = load_library(directory)
    out: dict[str, Condition] = {}

    def add(cond: Condition) -> None:
        if cond.name in out and out[cond.name] != cond:
            raise ValueError(f"two different conditions are named {cond.name!r}")
        out[cond.name] = cond

    for entry in entries:
        if isinstance(entry, Mapping):
            add(parse_condition(entry))
        elif entry in sets:
            for name in sets[entry]:
                add(defined[name])
        elif entry in defined:
            add(defined[entry])
        else:
            raise ValueError(
                f"unknown condition or set {entry!r}; sets: {sorted(sets)}; "
                f"conditions: {sorted(defined)}; or write one inline as a mapping"
            )
    return list(out.values())


__all__ = [
    "CONDITIONS_DIR",
    "Change",
    "Command",
    "Condition",
    "load_library",
    "parse_condition",
    "resolve_conditions",
]
