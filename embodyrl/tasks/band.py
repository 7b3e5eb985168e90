"""The evaluation band: what varies between the trials of one condition (docs/evaluation.md).

A real robot never starts twice from the same pose on the same floor with the same motors.
Each trial therefore draws, from the evaluation seed, its start heading (the full circle), a
small start roll and pitch, and narrow hardware-like nuisance values (floor friction, motor
strength, PD gains, nominal-pose offsets); sensor noise is on and pushes are off unless a
condition asks for them. Trial ``i`` draws the same values in every condition (the draws do
not depend on which conditions are evaluated), so conditions and description probes compare
like with like.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import torch

from embodyrl.embodiment.terms import EMBODIMENT_TERMS, TERM_NAMES, TERM_WIDTH, check_value

_DEG = math.pi / 180.0


@dataclass
class EvaluationBand:
    """Ranges (low, high) of the per-trial draws, each uniform, in the terms' own units, and
    the two switches. Every range field is the name of a randomisation term."""

    init_yaw: tuple[float, float] = (-math.pi, math.pi)  # rad: start heading, full circle
    init_roll_pitch: tuple[float, float] = (-3.0 * _DEG, 3.0 * _DEG)  # rad, each axis
    friction: tuple[float, float] = (0.7, 1.3)  # floor sliding friction coefficient
    motor_strength: tuple[float, float] = (0.9, 1.1)  # torque-limit factor, per joint
    kp_scale: tuple[float, float] = (0.9, 1.1)  # Kp factor, per joint
    kd_scale: tuple[float, float] = (0.9, 1.1)  # Kd factor, per joint
    nominal_offset: tuple[float, float] = (-0.02, 0.02)  # rad: nominal-pose offset, per joint
    sensor_noise: bool = True  # the env's SensorNoiseConfig defaults, on
    pushes: bool = False  # random trunk pushes in every condition (else only where asked)

    def __post_init__(self) -> None:
        for name in self.ranges():
            value = getattr(self, name)
            try:
                lo, hi = (float(v) for v in value)
            except (TypeError, ValueError):
                raise ValueError(f"band.{name}={value!r} must be two numbers (low, high)") from None
            if not lo <= hi:
                raise ValueError(f"band.{name}=({lo}, {hi}) is inverted: need low <= high")
            check_value(name, f"band.{name}", torch.tensor([lo, hi]))
            setattr(self, name, (lo, hi))
        for name in ("sensor_noise", "pushes"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"band.{name}={getattr(self, name)!r} must be true or false")

    @staticmethod
    def ranges() -> tuple[str, ...]:
        """The term names the band draws, in draw order."""
        names = {f.name for f in fields(EvaluationBand)} - {"sensor_noise", "pushes"}
        return tuple(n for n in TERM_NAMES if n in names)

    def as_terms(self) -> dict[str, dict[str, Any]]:
        """The band as overrides of the randomisation's default terms, e.g. to collect adapter
        data with the nuisance an evaluation draws: its ranges (``{"range": [low, high]}``),
        pushes as the band says, and every other nuisance term off (gravity offset); the
        embodiment's own terms (joint-limit scale, trunk-mass offset) are left to the caller."""
        terms: dict[str, dict[str, Any]] = {}
        for name in TERM_NAMES:
            if name in self.ranges():
                terms[name] = {"range": list(getattr(self, name))}
            elif name == "push":
                terms[name] = {"enabled": self.pushes}
            elif name not in EMBODIMENT_TERMS:
                terms[name] = {"enabled": False}
        return terms

    def draw(self, num_trials: int, seed: int) -> dict[str, torch.Tensor]:
        """Per-trial values {term: [num_trials, width]} from a generator seeded with ``seed``."""
        if num_trials < 1:
            raise ValueError(f"num_trials must be >= 1, got {num_trials}")
        rng = torch.Generator().manual_seed(int(seed))
        out = {}
        for name in self.ranges():
            lo, hi = getattr(self, name)
            out[name] = lo + (hi - lo) * torch.rand(num_trials, TERM_WIDTH[name], generator=rng)
        return out


__all__ = ["EvaluationBand"]
