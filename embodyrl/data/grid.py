"""The collection grid: which embodiment each trajectory of the dataset gets, and its split.

The paper's 36 embodiments are 6 joint-limit scales x 6 trunk-mass offsets evenly spanning
the training ranges ([0, 0.5] and [-3, +7] kg). A trajectory restricts **one leg** with its
scale and leaves the other three intact (scale 1), the leg rotating so that every
(embodiment, leg) pair occurs equally often: trajectory ``k`` has embodiment ``k % 36`` and leg
``(k + k // 36) % 4``, so any 144 consecutive trajectories hold each pair exactly once and
even the first 36 restrict every leg 9 times. Why one leg: each leg's restriction then shows
in that leg's own joints against three intact legs in the same trajectory, so the per-joint
targets are identifiable (restricting several legs by the same scale would make their labels
move together); and 3 of every 4 legs are intact, as on the nominal robot.

Split (8:2 by trajectory): trajectory ``k`` is validation when ``floor((k + 1) f) >
floor(k f)`` for the validation fraction ``f`` (every 5th trajectory at f = 0.2, spread
evenly over embodiments and legs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from embodyrl.embodiment.terms import fixed_tensor
from embodyrl.robots.go2 import constants as go2


def _even(low: float, high: float, n: int) -> tuple[float, ...]:
    return tuple(float(x) for x in np.linspace(low, high, n).round(6))


@dataclass
class CollectionGrid:
    """Joint-limit scales x trunk-mass offsets (kg), and the legs the scale is applied to."""

    joint_limit_scales: Sequence[float] = field(default_factory=lambda: _even(0.0, 0.5, 6))
    trunk_mass_offsets: Sequence[float] = field(default_factory=lambda: _even(-3.0, 7.0, 6))
    legs: Sequence[str] = go2.LEG_NAMES

    def __post_init__(self) -> None:
        self.joint_limit_scales = tuple(float(s) for s in self.joint_limit_scales)
        self.trunk_mass_offsets = tuple(float(m) for m in self.trunk_mass_offsets)
        self.legs = tuple(self.legs)
        if not self.joint_limit_scales or not self.trunk_mass_offsets or not self.legs:
            raise ValueError("the collection grid needs at least one scale, one mass and one leg")
        for s in self.joint_limit_scales:
            if not 0.0 <= s <= 1.0:
                raise ValueError(f"joint-limit scale {s} lies outside [0, 1]")
        for leg in self.legs:
            if leg not in go2.LEG_NAMES:
                raise ValueError(f"unknown leg {leg!r}; legs: {list(go2.LEG_NAMES)}")
        try:  # the trunk mass must stay within the term's own range
            fixed_tensor("trunk_mass_offset", list(self.trunk_mass_offsets))
        except ValueError as e:
            raise ValueError(
                f"grid.trunk_mass_offsets={list(self.trunk_mass_offsets)}: {e}"
            ) from None

    @property
    def num_embodiments(self) -> int:
        return len(self.joint_limit_scales) * len(self.trunk_mass_offsets)

    def assignment(self, traj: int) -> tuple[float, float, str]:
        """(joint-limit scale, trunk-mass offset, restricted leg) of trajectory ``traj``."""
        n = self.num_embodiments
        cell = traj % n
        scale = self.joint_limit_scales[cell // len(self.trunk_mass_offsets)]
        mass = self.trunk_mass_offsets[cell % len(self.trunk_mass_offsets)]
        leg = self.legs[(traj + traj // n) % len(self.legs)]
        return scale, mass, leg

    def term_values(self, trajs: Sequence[int]) -> dict:
        """Per-env fixed values of ``joint_limit_scale`` ({leg: [...]}) and
        ``trunk_mass_offset`` ([...]) for envs running trajectories ``trajs``."""
        rows = [self.assignment(k) for k in trajs]
        scales = {leg: [s if g == leg else 1.0 for s, _, g in rows] for leg in go2.LEG_NAMES}
        return {"joint_limit_scale": scales, "trunk_mass_offset": [m for _, m, _ in rows]}

    def describe(self) -> dict:
        """The grid as plain values (for the dataset card)."""
        return {
            "joint_limit_scales": list(self.joint_limit_scales),
            "trunk_mass_offsets_kg": list(self.trunk_mass_offsets),
            "legs": list(self.legs),
            "rule": "traj k: embodiment k % E (scale-major), leg (k + k // E) % len(legs); "
            "the other legs intact (scale 1)",
        }


def is_validation(traj: int, val_fraction: float) -> bool:
    """Whether trajectory ``traj`` belongs to the validation split."""
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction {val_fraction} must lie in [0, 1)")
    return math.floor((traj + 1) * val_fraction + 1e-9) > math.floor(traj * val_fraction + 1e-9)


def split_trajectories(num_trajectories: int, val_fraction: float) -> dict[str, list[int]]:
    """``{"train": [...], "val": [...]}`` trajectory ids, each ascending."""
    val = [k for k in range(num_trajectories) if is_validation(k, val_fraction)]
    chosen = set(val)
    return {"train": [k for k in range(num_trajectories) if k not in chosen], "val": val}
