"""Velocity command sampling: vx, vy and yaw rate from ranges, sometimes on one axis only,
sometimes all zero."""

from __future__ import annotations

import torch

from embodyrl.envs.config import CommandConfig


class CommandSampler:
    """Draws commands [k, 3] (vx, vy, yaw rate) on ``device`` with the caller's generator
    (on the same device)."""

    def __init__(self, cfg: CommandConfig, device: str | torch.device = "cpu") -> None:
        cfg.check()
        self.cfg = cfg
        ranges = torch.tensor([cfg.vx, cfg.vy, cfg.yaw_rate], dtype=torch.float32, device=device)
        self.low, self.width = ranges[:, 0], ranges[:, 1] - ranges[:, 0]

    def sample(self, n: int, generator: torch.Generator) -> torch.Tensor:
        """``n`` fresh commands."""
        u = torch.rand(n, 3, generator=generator, device=generator.device)
        cmd = self.low + u * self.width
        cmd = torch.where(cmd.abs() < self.cfg.deadband, torch.zeros_like(cmd), cmd)
        if self.cfg.axis_only_prob > 0.0:  # no extra draws otherwise: same stream as before
            cmd = self._keep_one_axis(cmd, generator)
        zero = torch.rand(n, 1, generator=generator, device=generator.device) < self.cfg.zero_prob
        return cmd.masked_fill(zero, 0.0)

    def _keep_one_axis(self, cmd: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """With probability ``axis_only_prob`` per command, zero all but one uniformly
        chosen axis (vx, vy or yaw rate)."""
        n = cmd.shape[0]
        on = {"generator": generator, "device": generator.device}
        chosen = torch.rand(n, 1, **on) < self.cfg.axis_only_prob
        axis = torch.randint(0, 3, (n, 1), **on)
        others = torch.arange(3, device=generator.device) != axis
        return cmd.masked_fill(chosen & others, 0.0)

    def resample_mask(self, n: int, generator: torch.Generator) -> torch.Tensor:
        """Bool [n]: which envs draw a new command this step."""
        return torch.rand(n, generator=generator, device=generator.device) < self.cfg.resample_prob
