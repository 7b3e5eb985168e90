"""Input checks shared by the env, its configs and the embodiment transforms.

Each raises with the bad value and what is allowed, so a wrong setting fails where it is
made, not many steps later in the physics.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
import torch


def check_bool(name: str, value: Any) -> bool:
    """``value`` must be a real bool (the YAML string "no" is not one)."""
    if not isinstance(value, bool | np.bool_):
        raise TypeError(f"{name} must be true or false, got {value!r} ({type(value).__name__})")
    return bool(value)


def check_number(
    name: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_open: bool = False,
) -> float:
    """``value`` must be a finite real number in [low, high] ((low, high] with ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    v = float(value)
    below = v <= low if low_open else v < low
    if not math.isfinite(v) or below or v > high:
        bracket = "(" if low_open else "["
        raise ValueError(f"{name}={value!r} is outside the allowed range {bracket}{low}, {high}]")
    return v


def check_count(name: str, value: Any, low: int = 1) -> int:
    """``value`` must be an integer >= ``low`` (not a bool, a float or a string)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_tensor_range(name: str, value: torch.Tensor, low: float, high: float) -> None:
    """Every element of ``value`` must be finite and within [low, high]."""
    if not bool(torch.isfinite(value).all()):
        raise ValueError(f"{name} has non-finite values; allowed: finite values in [{low}, {high}]")
    if value.numel() == 0:
        return
    lo, hi = value.min().item(), value.max().item()
    if lo < low or hi > high:
        bad = lo if lo < low else hi
        raise ValueError(f"{name} has value {bad:.6g} outside the allowed range [{low}, {high}]")


def env_ids(ids: Any, num_envs: int, what: str = "env ids") -> torch.Tensor:
    """Normalise env ids to a 1-D long tensor of indices in [0, num_envs).

    Accepts None (all envs), an int, a sequence / ndarray / tensor of ints, or a bool mask of
    length ``num_envs``. Refuses floats, strings, out-of-range ids and wrong-length masks.
    """
    if ids is None:
        return torch.arange(num_envs)
    if isinstance(ids, bool | np.bool_):
        raise TypeError(f"{what}: a single bool {ids!r} is not an env id; use a mask of length N")
    if isinstance(ids, numbers.Integral):
        ids = [int(ids)]
    if isinstance(ids, str | bytes):
        raise TypeError(f"{what} must be integers or a bool mask, got the string {ids!r}")
    try:
        t = torch.as_tensor(np.asarray(ids) if not isinstance(ids, torch.Tensor) else ids)
    except (TypeError, ValueError, RuntimeError):
        raise TypeError(f"{what} must be integers or a bool mask, got {ids!r}") from None
    t = t.reshape(-1)
    if t.numel() == 0 and t.dtype != torch.bool:
        return torch.zeros(0, dtype=torch.long)
    if t.dtype == torch.bool:
        if t.numel() != num_envs:
            raise ValueError(
                f"{what}: a bool mask must have one entry per env ({num_envs}), got {t.numel()}"
            )
        return t.nonzero()[:, 0]
    if t.dtype.is_floating_point or t.dtype.is_complex:
        raise TypeError(f"{what} must be integers or a bool mask, got {t.dtype} values {ids!r}")
    t = t.to(torch.long)
    if t.numel() and (int(t.min()) < 0 or int(t.max()) >= num_envs):
        raise IndexError(f"{what} must lie in [0, {num_envs}), got {t.tolist()}")
    return t
