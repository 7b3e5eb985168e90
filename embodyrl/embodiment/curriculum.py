"""Performance-based curriculum: one level in [0, 1] per env, moved by its episodes ([S]).

At each env's reset the level rises by ``step`` if the episode lasted the full episode
length and its mean xy velocity-tracking error was at most ``max_tracking_error`` (and, when
``max_yaw_error`` is set, its mean yaw-rate error at most that, so circling fails), else it
falls by ``step``. The level interpolates every term's range from its nominal value
(level 0) to the full range (level 1), and scales the env's penalties from
``penalty_floor`` (level 0) up to 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from embodyrl.envs.checks import check_count, check_number


@dataclass
class Curriculum:
    """The level rule.

    Args:
        initial_level: level of every env before its first episode.
        step: level change per episode (0.01: 100 levels).
        max_tracking_error: mean xy tracking error (m/s) that still counts as a success.
        episode_length: steps a successful episode lasts; None takes the env's
            ``cfg.episode_length``.
        penalty_floor: penalty scale at level 0 (1 at level 1).
        max_yaw_error: mean |yaw rate command - yaw rate| (rad/s) over the episode that
            still counts as a success; None: the yaw rate is not judged.
    """

    initial_level: float = 0.0
    step: float = 0.01
    max_tracking_error: float = 0.4
    episode_length: int | None = None
    penalty_floor: float = 0.3
    max_yaw_error: float | None = None

    def __post_init__(self) -> None:
        check_number("curriculum initial_level", self.initial_level, 0.0, 1.0)
        check_number("curriculum step", self.step, 0.0, 1.0, low_open=True)
        check_number("curriculum max_tracking_error", self.max_tracking_error, 0.0)
        check_number("curriculum penalty_floor", self.penalty_floor, 0.0, 1.0)
        if self.episode_length is not None:
            check_count("curriculum episode_length", self.episode_length)
        if self.max_yaw_error is not None:
            check_number("curriculum max_yaw_error", self.max_yaw_error, 0.0)

    def success(
        self,
        episode_steps: torch.Tensor,
        mean_error: torch.Tensor,
        episode_length: int,
        mean_yaw_error: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Bool per episode: full length and tracking errors within the thresholds."""
        length = self.episode_length or episode_length
        ok = (episode_steps >= length) & (mean_error <= self.max_tracking_error)
        if self.max_yaw_error is not None:
            if mean_yaw_error is None:
                raise ValueError(
                    f"curriculum max_yaw_error={self.max_yaw_error} is set, so success() "
                    "needs mean_yaw_error"
                )
            ok &= mean_yaw_error <= self.max_yaw_error
        return ok

    def update(self, level: torch.Tensor, success: torch.Tensor) -> torch.Tensor:
        """New levels: +step after a success, -step otherwise, clamped to [0, 1]."""
        delta = torch.where(success, self.step, -self.step).to(level.dtype)
        return (level + delta.reshape(level.shape)).clamp(0.0, 1.0)

    def penalty_scale(self, level: torch.Tensor) -> torch.Tensor:
        """Penalty multiplier for ``level``: ``penalty_floor`` at 0, rising linearly to 1."""
        return self.penalty_floor + (1.0 - self.penalty_floor) * level


def interpolate(
    low: float, high: float, nominal: float, level: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Range at ``level``: from (nominal, nominal) at 0 to (low, high) at 1."""
    return nominal + level * (low - nominal), nominal + level * (high - nominal)


__all__ = ["Curriculum", "interpolate"]
