"""Change schedules: abrupt embodiment changes at a chosen step of every episode.

``EmbodimentChange(step=250, env_ids=[0, 1], joint_limit_scale={"FR": 0.3})`` sets the
front-right leg's joint-limit scale of envs 0 and 1 at the 250th step of their episodes: the
physics of the step that brings ``step_count`` from 249 to 250 already runs with it, and the
observation that step returns (``step_count`` 250) is the first to describe it. It lasts
until the env's next reset, which draws a new embodiment; the schedule fires again in every
episode.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import torch

from embodyrl.embodiment.terms import STATE_TERMS, check_name, fixed_tensor

#: Terms that describe the body (every state term but the initial orientation).
PHYSICAL_TERMS: tuple[str, ...] = tuple(k for k in STATE_TERMS if not k.startswith("init_"))

#: Terms a change may set: the physical ones, plus ``push`` (a one-off (vx, vy) kick).
CHANGEABLE_TERMS: tuple[str, ...] = (*PHYSICAL_TERMS, "push")


class EmbodimentChange:
    """Set term values of some envs at step ``step`` of each of their episodes.

    Args:
        step: the episode step (>= 1) that first runs and reports the change: the step whose
            output carries ``step_count == step``.
        env_ids: the envs it applies to (None: all).
        **values: term values in the units of the terms (see :func:`fixed_tensor`): one
            value for all selected envs or one row per env of ``env_ids``.
    """

    def __init__(
        self, step: int, env_ids: Sequence[int] | torch.Tensor | None = None, **values: Any
    ) -> None:
        if int(step) != step or step < 1:
            raise ValueError(f"change step must be an integer >= 1, got {step!r}")
        if not values:
            raise ValueError("an EmbodimentChange needs at least one term value")
        self.step = int(step)
        self.env_ids = None
        if env_ids is not None:
            ids = torch.as_tensor(env_ids, dtype=torch.long).reshape(-1)
            if ids.numel() == 0 or bool((ids < 0).any()) or len(ids.unique()) != len(ids):
                raise ValueError(f"change env_ids must be distinct ids >= 0, got {ids.tolist()}")
            self.env_ids = ids
        self.values: dict[str, torch.Tensor] = {}
        for name, value in values.items():
            check_name(name, CHANGEABLE_TERMS)
            self.values[name] = fixed_tensor(name, value)
            rows = self.values[name].shape[0]
            if self.env_ids is not None and rows not in (1, len(self.env_ids)):
                raise ValueError(
                    f"change of {name!r} has {rows} rows for {len(self.env_ids)} env ids"
                )

    def __repr__(self) -> str:
        ids = None if self.env_ids is None else self.env_ids.tolist()
        return f"EmbodimentChange(step={self.step}, env_ids={ids}, terms={list(self.values)})"

    def check(self, num_envs: int) -> None:
        """Fail when the change does not fit a batch of ``num_envs`` envs."""
        if self.env_ids is not None and int(self.env_ids.max()) >= num_envs:
            raise ValueError(f"{self}: env ids must lie in [0, {num_envs})")
        for name, v in self.values.items():
            if self.env_ids is None and v.shape[0] not in (1, num_envs):
                raise ValueError(f"{self}: {name!r} has {v.shape[0]} rows for {num_envs} envs")

    def due(self, step_count: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(env ids due now, their row in per-env values), given the env's ``step_count`` [N]
        before the step is taken."""
        on = step_count.device
        every = torch.arange(len(step_count), device=on)
        ids = every if self.env_ids is None else self.env_ids.to(on)
        rows = (step_count.reshape(-1)[ids] == self.step - 1).nonzero()[:, 0]
        return ids[rows], rows

    def value(self, name: str, rows: torch.Tensor) -> torch.Tensor:
        """Values [k, width] of term ``name`` for the due rows."""
        v = self.values[name].to(rows.device)
        return v.expand(len(rows), v.shape[-1]).clone() if v.shape[0] == 1 else v[rows].clone()


class ChangeSchedule:
    """A list of :class:`EmbodimentChange` (or mappings of their arguments, for YAML)."""

    def __init__(self, changes: Iterable[EmbodimentChange | Mapping[str, Any]] = ()) -> None:
        self.changes = [
            c if isinstance(c, EmbodimentChange) else EmbodimentChange(**c) for c in changes
        ]

    def __len__(self) -> int:
        return len(self.changes)

    def __iter__(self):
        return iter(self.changes)

    def terms(self) -> set[str]:
        """Names of the terms any change sets."""
        return {name for c in self.changes for name in c.values}


__all__ = ["CHANGEABLE_TERMS", "PHYSICAL_TERMS", "ChangeSchedule", "EmbodimentChange"]
