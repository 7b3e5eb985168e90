"""Build (nested) dataclass configs from plain mappings such as Hydra's ``DictConfig``."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")


def to_plain(obj: Any) -> Any:
    """A Hydra/OmegaConf node as plain Python containers (other objects unchanged)."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf
    except ImportError:  # pragma: no cover - omegaconf ships with hydra-core
        return obj
    if isinstance(obj, DictConfig | ListConfig):
        return OmegaConf.to_container(obj, resolve=True)
    return obj


def dataclass_from_dict(cls: type[T], values: Mapping[str, Any] | None, where: str = "") -> T:
    """Instantiate dataclass ``cls`` from ``values``, recursing into dataclass fields.

    Unknown keys raise a ``ValueError`` that names the key, where it was found and the
    allowed keys; lists become tuples where the field's default is a tuple.
    """
    values = to_plain(values) or {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        given = ", ".join(f"{where + '.' if where else ''}{k}={values[k]!r}" for k in unknown)
        raise ValueError(
            f"unknown config keys {unknown} in {where or cls.__name__} ({given}); "
            f"allowed: {sorted(fields)}"
        )
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for name, value in values.items():
        hint = hints.get(name)
        if dataclasses.is_dataclass(hint) and isinstance(value, Mapping):
            value = dataclass_from_dict(hint, value, f"{where}.{name}" if where else name)
        elif isinstance(value, list) and typing.get_origin(hint) is tuple:
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


def refuse_unknown_keys(cfg: Mapping[str, Any], declared: Mapping[str, Any], recipe: str) -> None:
    """Refuse top-level keys of ``cfg`` that the recipe's own config (``declared``, composed
    with no overrides) does not have, such as ``+trails=10``: a ``ValueError`` naming them,
    their values and the keys the recipe has."""
    allowed = sorted(set(declared) - {"hydra"})
    unknown = sorted(set(cfg) - set(allowed) - {"hydra"})
    if unknown:
        given = ", ".join(f"{k}={cfg[k]!r}" for k in unknown)
        raise ValueError(
            f"unknown config keys {unknown} ({given}); recipes/{recipe}.py has {allowed}"
        )


SIZES = ("full", "smoke")


def refuse_experiment_value(key: str, value: Any, allowed: str) -> None:
    """Raise the ``ValueError`` every experiment config gives for a bad ``experiment.<key>``."""
    raise ValueError(f"experiment.{key}={value!r} is not allowed: use {allowed}")


def spec_at_size(spec: Mapping[str, Any] | None, size: str, cls: type) -> dict[str, Any]:
    """An experiment file's contents at ``size``: at ``smoke`` its ``smoke:`` block of
    overrides applied; every key checked against the fields of dataclass ``cls`` (a
    ``ValueError`` naming the unknown ones and the allowed)."""
    spec = dict(to_plain(spec) or {})
    smoke = spec.pop("smoke", None) or {}
    if size not in SIZES:
        refuse_experiment_value("size", size, "full or smoke")
    if size == "smoke":
        spec.update(smoke)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise ValueError(f"experiment: unknown keys {unknown}; allowed: {sorted(known)} and smoke")
    return spec
