"""Sensor noise on the policy's proprioception (``SensorNoiseConfig``), from the env's generator.

Only what a real Go2 measures gets noise: joint positions and velocities (encoders) and the
trunk's angular velocity and projected gravity (IMU). The truth (``physics_state()``,
``privileged``, rewards, terminations) never sees it.
"""

from __future__ import annotations

import torch

from embodyrl.envs.config import SensorNoiseConfig

#: Kinematic signals that get noise, in draw order.
NOISY_SIGNALS = ("q", "qdot", "ang_vel", "projected_gravity")


class SensorNoise:
    """Adds N(0, std^2) per component to the kinematics the observation is built from."""

    def __init__(
        self, cfg: SensorNoiseConfig, num_joints: int, device: str | torch.device = "cpu"
    ) -> None:
        self.enabled = bool(cfg.enabled)
        widths = (num_joints, num_joints, 3, 3)
        stds = (cfg.joint_pos, cfg.joint_vel, cfg.ang_vel, cfg.gravity)
        pairs = zip(widths, stds, strict=True)
        self._std = torch.cat([torch.full((w,), float(s), device=device) for w, s in pairs])
        self._widths = widths

    def apply(
        self, kin: dict[str, torch.Tensor], generator: torch.Generator
    ) -> dict[str, torch.Tensor]:
        """``kin`` with noisy ``q``, ``qdot``, ``ang_vel``, ``projected_gravity`` (a new dict);
        ``kin`` itself when noise is off (no draw, so the generator's stream is unchanged)."""
        if not self.enabled:
            return kin
        n = kin["q"].shape[0]
        eps = torch.randn(n, self._std.numel(), generator=generator, device=generator.device)
        eps = eps * self._std
        noisy = dict(kin)
        for key, part in zip(NOISY_SIGNALS, eps.split(self._widths, dim=-1), strict=True):
            noisy[key] = kin[key] + part
        return noisy
