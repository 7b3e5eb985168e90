"""The env's device and its sync-free updates: masked forms of what ``Go2Env`` does to some envs.

On the CPU the env picks the envs a reset, a command redraw or a blow-up concerns on the host
(``mask.nonzero()``, ``bool(mask.any())``) and works on those rows only. On a GPU each such
read waits for the device, so with ``Go2EnvConfig.sync_free`` the env (and the embodiment
randomisation) instead computes new values for every env and keeps them where a bool mask
[N] is set: the same updates, no host read (docs/gpu.md). Random draws are then made for every
env, so the random stream differs from the CPU path's (the distributions are the same).
"""

from __future__ import annotations

import torch

from embodyrl.envs.config import Go2EnvConfig
from embodyrl.envs.kinematics import wrap_angle
from embodyrl.sim import SimBackend


def env_device(
    cfg: Go2EnvConfig, backend: SimBackend | None, device: str | torch.device | None
) -> torch.device:
    """Where a ``Go2Env``'s tensors live: ``device`` when given, else the simulator's
    (``backend.device``, or ``cfg.warp_device`` for ``backend=warp``; the C engine's is the
    CPU). The C engine cannot feed an env on another device."""
    if device is None:
        if backend is not None:
            return torch.device(backend.device)
        device = cfg.warp_device if cfg.backend == "warp" else "cpu"
    device = torch.device(device)
    if device.type == "cuda" and device.index is None and torch.cuda.is_available():
        device = torch.device("cuda", torch.cuda.current_device())  # Warp's "cuda" is this one
    c_engine = backend.device.type == "cpu" if backend is not None else cfg.backend != "warp"
    if device.type != "cpu" and c_engine:
        raise ValueError(
            f"device={str(device)!r} needs a simulator on that device: the C engine "
            "(backend='mujoco_cpu') runs on the CPU; use backend='warp' with warp_device"
        )
    return device


def resolve_sync_free(setting: bool | str, device: torch.device) -> bool:
    """``Go2EnvConfig.sync_free`` as a bool: ``"auto"`` is True on a GPU."""
    return device.type != "cpu" if setting == "auto" else bool(setting)


def where_rows(mask: torch.Tensor, new: torch.Tensor, old: torch.Tensor) -> torch.Tensor:
    """``new`` in the rows (leading dim) where ``mask`` [N] is set, ``old`` elsewhere."""
    return torch.where(mask.reshape(-1, *([1] * (old.dim() - 1))), new, old)


class SyncFreeMixin:
    """Masked updates of :class:`~embodyrl.envs.Go2Env` (``mask``: bool [N] on its device).

    The ``*_where`` setters take values for every env and write them where ``mask`` is set,
    without the checks of their public counterparts (their callers draw the values from
    validated ranges): they are for the embodiment randomisation's sync-free path."""

    def _reset_where(self, mask: torch.Tensor) -> None:
        """Start new episodes in the envs of ``mask``."""
        qpos, qvel = self._start_state(self._all_ids)
        self.sim.reset_where(mask, qpos, qvel)
        command = self.commands.sample(self.num_envs, self._rng)
        self.command = where_rows(mask, command, self.command)
        heading = wrap_angle(self._init_rpy[:, 2])
        self._heading_target = where_rows(mask, heading, self._heading_target)
        for name in ("_prev_action", "_step_count", "_air_time", "_foot_contact"):
            value = getattr(self, name)
            setattr(self, name, where_rows(mask, torch.zeros_like(value), value))

    def _resample_where(self, mask: torch.Tensor, yaw: torch.Tensor) -> None:
        """New commands (and headings to hold: the current yaw) for the envs of ``mask``."""
        command = self.commands.sample(self.num_envs, self._rng)
        self.command = where_rows(mask, command, self.command)
        self._heading_target = where_rows(mask, yaw, self._heading_target)

    def write_embodiment_where(self, mask: torch.Tensor, fields: dict[str, torch.Tensor]) -> None:
        """Embodiment ``fields`` (each [N, ...]) for the envs of ``mask``, in the observed
        description and in physics (every env's model is rewritten, the others unchanged)."""
        for name, value in fields.items():
            current = getattr(self.body, name)
            current.copy_(where_rows(mask, value.to(current.dtype), current))
        self._write_embodiment(self._all_ids, fields)

    def push_where(self, mask: torch.Tensor, delta_v: torch.Tensor) -> None:
        """Kick the trunks of the envs of ``mask`` by ``delta_v`` [N, 3] (m/s)."""
        self.sim.push(self._all_ids, where_rows(mask, delta_v, torch.zeros_like(delta_v)))

    def set_start_pose_where(self, mask: torch.Tensor, roll_pitch_yaw: torch.Tensor) -> None:
        """(roll, pitch, yaw) [N, 3] at the next reset of the envs of ``mask``."""
        self._init_rpy = where_rows(mask, roll_pitch_yaw, self._init_rpy)

    def set_penalty_scale_where(self, mask: torch.Tensor, scale: torch.Tensor) -> None:
        """Penalty factors [N] of the envs of ``mask``."""
        self._penalty_scale = where_rows(mask, scale.to(torch.float32), self._penalty_scale)


__all__ = ["SyncFreeMixin", "env_device", "resolve_sync_free", "where_rows"]
