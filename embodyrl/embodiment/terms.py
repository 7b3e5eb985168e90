"""Randomisation terms: one small config per randomised quantity, checked at construction.

Every term draws U[low, high] per slot (a leg, a joint, an axis) at full curriculum level,
keeps ``nominal`` when disabled, and can be pinned with ``fixed``. Defaults are the paper's
final ranges (Table "randomization scheme") plus the nominal-position offset of [S].
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch

from embodyrl.envs.body import (
    GO2_NOMINAL,
    MAX_PUSH,
    MAX_START_TILT,
    check_field,
    scaled_joint_range,
)
from embodyrl.envs.checks import check_bool, check_number, check_tensor_range
from embodyrl.robots.go2 import constants as go2

LEG_NAMES = go2.LEG_NAMES
JOINTS_PER_LEG = len(go2.JOINT_KINDS)


@dataclass
class Term:
    """One randomised quantity.

    Args:
        range: (low, high) of the uniform draw at curriculum level 1.
        nominal: the unperturbed value: used at curriculum level 0 and when disabled.
        enabled: False keeps ``nominal``.
        fixed: always this value instead of a draw (a number, one value per slot, one row
            per env, or for ``joint_limit_scale`` a ``{leg: value}`` dict).
        curriculum: False draws from the full range at every curriculum level.
    """

    range: tuple[float, float] = (0.0, 0.0)
    nominal: float = 0.0
    enabled: bool = True
    fixed: Any = None
    curriculum: bool = True


@dataclass
class JointLimitTerm(Term):
    """Per-leg joint-limit scale f: each leg is constrained with probability ``prob``, then
    locked (f = 0) with probability ``lock_prob`` (one number, or ``{leg: p}`` with missing
    legs 0) or else f ~ U[range]; unconstrained legs keep f = 1 (the intact joint).
    ``lock_prob`` > 0 gives locked legs bodies of their own: under U[0, 0.5] alone a fully
    locked leg is a measure-zero body."""

    range: tuple[float, float] = (0.0, 0.5)
    nominal: float = 1.0
    prob: float = 0.25
    lock_prob: float | Mapping[str, float] = 0.0


@dataclass
class PushTerm(Term):
    """Horizontal trunk kicks: at random times (mean interval ``interval_s``) the trunk's
    (vx, vy) velocity jumps by U[range] m/s per component."""

    range: tuple[float, float] = (-1.0, 1.0)
    interval_s: float = 8.0


_DEG = math.pi / 180.0

#: name -> (default term, slots per env). The order is the sampling order.
_DEFAULTS: dict[str, tuple[Term, int]] = {
    "joint_limit_scale": (JointLimitTerm(), len(LEG_NAMES)),
    "trunk_mass_offset": (Term(range=(-3.0, 7.0)), 1),
    "motor_strength": (Term(range=(0.5, 1.5), nominal=1.0), go2.NUM_JOINTS),
    "kp_scale": (Term(range=(0.5, 1.5), nominal=1.0), go2.NUM_JOINTS),
    "kd_scale": (Term(range=(0.5, 1.5), nominal=1.0), go2.NUM_JOINTS),
    "friction": (Term(range=(0.05, 2.0), nominal=1.0), 1),
    "gravity_offset": (Term(range=(-1.0, 1.0)), 3),
    "nominal_offset": (Term(range=(-0.05, 0.05)), go2.NUM_JOINTS),
    "init_roll_pitch": (Term(range=(-11.25 * _DEG, 11.25 * _DEG)), 2),
    "init_yaw": (Term(range=(-math.pi, math.pi), curriculum=False), 1),
    "push": (PushTerm(), 2),
}

TERM_NAMES: tuple[str, ...] = tuple(_DEFAULTS)
"""All term names, in sampling order."""

#: The terms that make the body the adapter identifies; the others are nuisance.
EMBODIMENT_TERMS: tuple[str, ...] = ("joint_limit_scale", "trunk_mass_offset")

TERM_WIDTH: dict[str, int] = {k: w for k, (_, w) in _DEFAULTS.items()}
"""Slots per env of each term: legs (4), joints (12), axes (3 or 2) or one value."""

#: Terms that are state of an episode (kept per env, observed); ``push`` is an event.
STATE_TERMS: tuple[str, ...] = tuple(k for k in TERM_NAMES if k != "push")

#: Embodiment fields (of :class:`~embodyrl.embodiment.params.Embodiment`) each term moves.
TERM_FIELDS: dict[str, tuple[str, ...]] = {
    "joint_limit_scale": ("joint_range",),
    "trunk_mass_offset": ("trunk_mass",),
    "motor_strength": ("torque_limit",),
    "kp_scale": ("kp",),
    "kd_scale": ("kd",),
    "friction": ("friction",),
    "gravity_offset": ("gravity",),
    "nominal_offset": ("nominal", "joint_range"),
    "init_roll_pitch": (),
    "init_yaw": (),
    "push": (),
}


def default_terms() -> dict[str, Term]:
    """Fresh copies of the default terms (the paper's final ranges)."""
    return {k: dataclasses.replace(t) for k, (t, _) in _DEFAULTS.items()}


def check_name(name: str, allowed: Sequence[str] = TERM_NAMES) -> None:
    """Fail with the known names when ``name`` is not a term."""
    if name not in allowed:
        raise ValueError(f"unknown randomisation term {name!r}; known terms: {list(allowed)}")


def _rows(value: torch.Tensor | float, width: int) -> torch.Tensor:
    """Term values as [M, width] rows (a scalar, a range pair or per-slot values)."""
    t = torch.as_tensor(value, dtype=torch.float32)
    if t.dim() >= 1 and t.shape[-1] == width and width > 1:
        return t.reshape(-1, width)
    return t.reshape(-1, 1).expand(-1, width)


def fields_from_terms(values: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Embodiment fields [k, ...] implied by state-term values [k, width]; terms not given
    take their default nominal. The one mapping from terms to physics (transform and checks).
    """
    first = next(iter(values.values()))
    k, go2_nominal = first.shape[0], _nominal_on(first.device)

    def get(name: str) -> torch.Tensor:
        if name in values:
            return values[name]
        return torch.full((k, TERM_WIDTH[name]), _DEFAULTS[name][0].nominal, device=first.device)

    nominal = go2_nominal["nominal"] + get("nominal_offset")
    scale = get("joint_limit_scale").repeat_interleave(JOINTS_PER_LEG, dim=-1)
    return {
        "trunk_mass": go2.TRUNK_MASS + get("trunk_mass_offset")[:, 0],
        "joint_range": scaled_joint_range(go2_nominal["joint_range"], nominal, scale),
        "nominal": nominal,
        "torque_limit": go2_nominal["torque_limit"] * get("motor_strength"),
        "kp": go2.KP * get("kp_scale"),
        "kd": go2.KD * get("kd_scale"),
        "friction": get("friction")[:, 0],
        "gravity": go2_nominal["gravity"] + get("gravity_offset"),
    }


_NOMINAL_ON: dict[torch.device, dict[str, torch.Tensor]] = {}


def _nominal_on(device: torch.device) -> dict[str, torch.Tensor]:
    """``GO2_NOMINAL`` on ``device`` (copied there once, not at every step)."""
    if device not in _NOMINAL_ON:
        _NOMINAL_ON[device] = {k: v.to(device) for k, v in GO2_NOMINAL.items()}
    return _NOMINAL_ON[device]


#: Bounds of the terms that move no embodiment field (or need a tighter bound than it).
_TERM_BOUNDS: dict[str, tuple[float, float]] = {
    "joint_limit_scale": (0.0, 1.0),
    "init_roll_pitch": (-MAX_START_TILT, MAX_START_TILT),
    "init_yaw": (-2 * math.pi, 2 * math.pi),
    "push": (-MAX_PUSH, MAX_PUSH),
}


def check_value(name: str, what: str, value: torch.Tensor | float) -> None:
    """Reject values of term ``name`` (``what`` names the setting) that would make the
    physics meaningless: checked through the embodiment fields they produce, with the one
    field validator (:func:`~embodyrl.envs.body.check_field`)."""
    where = f"term {name!r}: {what}"
    rows = _rows(value, TERM_WIDTH[name])
    if name in _TERM_BOUNDS:
        check_tensor_range(where, rows, *_TERM_BOUNDS[name])
    if not TERM_FIELDS[name]:
        return
    fields = fields_from_terms({name: rows})
    for field in TERM_FIELDS[name]:
        try:
            check_field(field, fields[field])
        except ValueError as err:
            shown = rows.unique().tolist() if rows.numel() <= 24 else "values"
            raise ValueError(f"{where} {shown} is not allowed: {err}") from None


def check_legs(where: str, per_leg: Mapping[str, Any]) -> None:
    """Fail, naming ``where`` and the known legs, when a ``{leg: value}`` key is no leg."""
    for leg in per_leg:
        if leg not in LEG_NAMES:
            raise ValueError(f"{where}: unknown leg {leg!r}; legs: {list(LEG_NAMES)}")


def leg_probabilities(where: str, value: float | Mapping[str, float]) -> torch.Tensor:
    """A probability per leg [4] from one number or a ``{leg: p}`` dict (missing legs 0);
    ``where`` names the setting in the error."""
    if isinstance(value, Mapping):
        check_legs(where, value)
        probs = [value.get(leg, 0.0) for leg in LEG_NAMES]
    else:
        probs = [value] * len(LEG_NAMES)
    for leg, p in zip(LEG_NAMES, probs, strict=True):
        check_number(f"{where} ({leg})", p, 0.0, 1.0)
    return torch.tensor([float(p) for p in probs])


def fixed_tensor(name: str, value: Any) -> torch.Tensor:
    """A fixed value of term ``name`` as float32 [M, width] (M = 1 or one row per env).

    Accepts a number, ``width`` numbers (one per slot), M numbers for a one-slot term, an
    [M, width] array, or for ``joint_limit_scale`` a ``{leg: number or M numbers}`` dict whose
    missing legs stay intact (1.0).
    """
    check_name(name)
    width = TERM_WIDTH[name]
    if isinstance(value, Mapping):
        if name != "joint_limit_scale":
            raise ValueError(f"term {name!r}: a {{leg: value}} dict only fits joint_limit_scale")
        check_legs(f"term {name!r}", value)
        cols = [torch.as_tensor(value.get(leg, 1.0), dtype=torch.float32) for leg in LEG_NAMES]
        rows = max(c.numel() for c in cols)
        t = torch.stack([c.reshape(-1).expand(rows) for c in cols], dim=-1)
    else:
        t = torch.as_tensor(value, dtype=torch.float32)
        if t.dim() == 0:
            t = t.expand(1, width)
        elif t.dim() == 1:
            t = t.unsqueeze(-1) if width == 1 else t.unsqueeze(0)
        if t.dim() != 2 or t.shape[-1] not in (1, width):
            raise ValueError(
                f"term {name!r}: fixed value of shape {tuple(t.shape)} does not fit [envs, {width}]"
            )
        t = t.expand(t.shape[0], width)
    t = t.clone()
    check_value(name, "value", t)
    return t


def validate_term(name: str, term: Term) -> Term:
    """Check one term (messages name it) and return it with a float tuple range."""
    check_name(name)
    default = _DEFAULTS[name][0]
    if not isinstance(term, type(default)):
        raise TypeError(f"term {name!r} must be a {type(default).__name__}, got {type(term)}")
    try:
        lo, hi = (float(x) for x in term.range)
    except (TypeError, ValueError):
        raise ValueError(f"term {name!r}: range must be two numbers, got {term.range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"term {name!r}: range {term.range!r} is not finite")
    if lo > hi:
        raise ValueError(f"term {name!r}: inverted range ({lo}, {hi}): low > high")
    nominal = check_number(f"term {name!r}: nominal", term.nominal)
    term = dataclasses.replace(term, range=(lo, hi), nominal=nominal)
    check_value(name, "range", torch.tensor([lo, hi]))
    check_value(name, "nominal", term.nominal)
    check_bool(f"term {name!r}: enabled", term.enabled)
    check_bool(f"term {name!r}: curriculum", term.curriculum)
    if term.fixed is not None:
        fixed_tensor(name, term.fixed)
    if isinstance(term, JointLimitTerm):
        check_number(f"term {name!r}: prob", term.prob, 0.0, 1.0)
        leg_probabilities(f"term {name!r}: lock_prob", term.lock_prob)
    if isinstance(term, PushTerm):
        check_number(f"term {name!r}: interval_s", term.interval_s, 0.0, low_open=True)
    return term


def make_terms(overrides: Mapping[str, Any] | None = None) -> dict[str, Term]:
    """The default terms with ``overrides`` applied, all validated.

    An override is a :class:`Term`, a mapping of fields to replace (YAML-friendly),
    ``False``/``True`` to switch the term off/on, or any other value to fix it.
    """
    terms = default_terms()
    for name, value in (overrides or {}).items():
        check_name(name)
        default = terms[name]
        fields = {f.name for f in dataclasses.fields(default)}
        if isinstance(value, Term):
            terms[name] = value
        elif isinstance(value, Mapping) and not (
            name == "joint_limit_scale" and not set(value) & fields  # a {leg: scale} dict
        ):
            unknown = sorted(set(value) - fields)
            if unknown:
                raise ValueError(
                    f"term {name!r}: unknown fields {unknown}; known: {sorted(fields)}"
                )
            terms[name] = dataclasses.replace(default, **dict(value))
        elif isinstance(value, bool):
            terms[name] = dataclasses.replace(default, enabled=value)
        elif value is None:
            raise ValueError(f"term {name!r}: None is not a setting; use False to switch it off")
        else:
            terms[name] = dataclasses.replace(default, fixed=value)
    return {name: validate_term(name, term) for name, term in terms.items()}


__all__ = [
    "EMBODIMENT_TERMS",
    "JointLimitTerm",
    "PushTerm",
    "STATE_TERMS",
    "TERM_FIELDS",
    "TERM_NAMES",
    "TERM_WIDTH",
    "Term",
    "check_value",
    "default_terms",
    "fields_from_terms",
    "fixed_tensor",
    "make_terms",
    "validate_term",
]
