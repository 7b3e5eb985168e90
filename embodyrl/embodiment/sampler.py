"""Draw term values for a set of envs from the terms, their curriculum levels and a generator.

Kept apart from the transform so the distributions can be tested (and used) without physics.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import torch

from embodyrl.embodiment.curriculum import interpolate
from embodyrl.embodiment.terms import (
    TERM_NAMES,
    TERM_WIDTH,
    JointLimitTerm,
    Term,
    fixed_tensor,
    leg_probabilities,
)


class TermSampler:
    """Samples values [k, width] of each term for envs ``ids`` at levels [k, 1]."""

    def __init__(self, terms: Mapping[str, Term]) -> None:
        self.terms = dict(terms)
        self.fixed = {
            k: fixed_tensor(k, t.fixed) for k, t in self.terms.items() if t.fixed is not None
        }
        self.lock = {  # per-leg lock probabilities [4], worked out once, not at every draw
            k: leg_probabilities(f"term {k!r}: lock_prob", t.lock_prob)
            for k, t in self.terms.items()
            if isinstance(t, JointLimitTerm)
        }
        self._locks = {k for k, p in self.lock.items() if bool(p.any())}  # no read per draw

    def to(self, device: str | torch.device) -> TermSampler:
        """Keep the fixed values and lock probabilities on ``device`` (where draws are made)."""
        self.fixed = {k: v.to(device) for k, v in self.fixed.items()}
        self.lock = {k: v.to(device) for k, v in self.lock.items()}
        return self

    def fixed_rows(self) -> dict[str, int]:
        """Rows of each per-env fixed value (terms with one shared value are left out)."""
        return {k: v.shape[0] for k, v in self.fixed.items() if v.shape[0] > 1}

    def nominal(self, name: str, k: int, device: str | torch.device = "cpu") -> torch.Tensor:
        return torch.full((k, TERM_WIDTH[name]), self.terms[name].nominal, device=device)

    def bounds(self, name: str, level: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(low, high) [k, 1] of term ``name`` at ``level`` [k, 1]."""
        term = self.terms[name]
        lvl = level if term.curriculum else torch.ones_like(level)
        return interpolate(*term.range, term.nominal, lvl)

    def sample(
        self, name: str, ids: torch.Tensor, level: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        """Values [k, width] of term ``name`` for envs ``ids`` at levels ``level`` [k, 1]."""
        term, k, width = self.terms[name], len(ids), TERM_WIDTH[name]
        if not term.enabled:
            return self.nominal(name, k, level.device)
        if name in self.fixed:
            fixed = self.fixed[name]
            return fixed.expand(k, width).clone() if fixed.shape[0] == 1 else fixed[ids].clone()
        low, high = self.bounds(name, level)
        on = {"generator": generator, "device": generator.device}
        value = low + (high - low) * torch.rand(k, width, **on)
        if isinstance(term, JointLimitTerm):
            constrained = torch.rand(k, width, **on) < term.prob
            lock = self.lock[name]
            if name in self._locks:  # drawn only when asked: older streams stay as they were
                locked = torch.rand(k, width, **on) < lock
                value = torch.where(locked, torch.zeros_like(value), value)
            value = torch.where(constrained, value, torch.full_like(value, term.nominal))
        return value

    def sample_all(
        self,
        ids: torch.Tensor,
        level: torch.Tensor,
        generator: torch.Generator,
        names: Iterable[str] = TERM_NAMES,
    ) -> dict[str, torch.Tensor]:
        """Values of several terms, drawn in :data:`TERM_NAMES` order."""
        wanted = set(names)
        return {n: self.sample(n, ids, level, generator) for n in TERM_NAMES if n in wanted}


__all__ = ["TermSampler"]
