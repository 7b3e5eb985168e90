"""Velocity command sampling: vx, vy and yaw rate from ranges, sometimes all zero."""

from __future__ import annotations

import torch

from embodyrl.envs.config import CommandConfig


class CommandSampler:
    """Draws commands [k, 3] (vx, vy, yaw rate) with its own generator."""

    def __init__(self, cfg: CommandConfig) -> None:
        cfg.check()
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
