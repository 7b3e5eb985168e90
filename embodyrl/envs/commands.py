"""Velocity command sampling: vx, vy and yaw rate from ranges, sometimes all zero."""

from __future__ import annotations

import torch

from embodyrl.envs.config import CommandConfig


def _check_range(name: str, lo_hi: tuple[float, float]) -> None:
    lo, hi = lo_hi
    if not lo <= hi:
        raise ValueError(f"command range {name}={lo_hi} is inverted: need low <= high")


class CommandSampler:
    """Draws commands [k, 3] (vx, vy, yaw rate) with its own generator."""

    def __init__(self, cfg: CommandConfig) -> None:
        for name in ("vx", "vy", "yaw_rate"):
            _check_range(name, getattr(cfg, name))
        for name in ("resample_prob", "zero_prob"):
            p = getattr(cfg, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name}={p} must be a probability in [0, 1]")
        self.cfg = cfg
        ranges = torch.tensor([cfg.vx, cfg.vy, cfg.yaw_rate], dtype=torch.float32)
        self.low, self.width = ranges[:, 0], ranges[:, 1] - ranges[:, 0]

    def sample(self, n: int, generator: torch.Generator) -> torch.Tensor:
        """``n`` fresh commands."""
        u = torch.rand(n, 3, generator=generator)
        cmd = self.low + u * self.width
        cmd = torch.where(cmd.abs() < self.cfg.deadband, torch.zeros_like(cmd), cmd)
        zero = torch.rand(n, 1, generator=generator) < self.cfg.zero_prob
        return cmd.masked_fill(zero, 0.0)

    def resample_mask(self, n: int, generator: torch.Generator) -> torch.Tensor:
        """Bool [n]: which envs draw a new command this step."""
        return torch.rand(n, generator=generator) < self.cfg.resample_prob
