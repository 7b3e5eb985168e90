"""The body interventions of :class:`~embodyrl.envs.go2_env.Go2Env`: change an env's
embodiment, kick its trunk, set its next start pose or its penalty factor. Transforms
(randomisation, curricula, change schedules) and evaluation act on the env only through these.
Every value is checked before anything changes.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import torch

from embodyrl.envs.body import FIELDS, MAX_PUSH, MAX_START_TILT, check_field
from embodyrl.envs.checks import check_tensor_range, env_ids

EnvIds = torch.Tensor | Iterable[int] | int | None


class BodyInterventionsMixin:
    """The env's public setters; needs ``num_envs``, ``device``, ``body``, ``sim``, ``cfg`` and
    the buffers ``_all_ids``, ``_init_rpy``, ``_penalty_scale`` and ``_description``."""

    def env_ids(self, ids: EnvIds = None) -> torch.Tensor:
        """``ids`` as a long tensor of env indices on the env's device (the forms accepted:
        :class:`~embodyrl.envs.go2_env.Go2Env`); ``None``: every env (a shared tensor: do not
        write to it)."""
        if ids is None:
            return self._all_ids
        return env_ids(ids, self.num_envs).to(self.device)

    def set_embodiment(self, env_ids: EnvIds = None, **values: Any) -> None:
        """Change embodiment fields of ``env_ids`` in physics and in the observed description,
        e.g. ``env.set_embodiment([3], trunk_mass=11.9)``. Fields are those of
        :class:`Embodiment`; values broadcast to ``[k, ...]``. Everything is validated
        (bounds in docs/embodiment.md) before anything changes.
        """
        unknown = sorted(set(values) - set(FIELDS))
        if unknown:
            raise ValueError(f"unknown embodiment fields {unknown}; known: {list(FIELDS)}")
        ids = self.env_ids(env_ids)
        new: dict[str, torch.Tensor] = {}
        for name, value in values.items():
            target = getattr(self.body, name)[ids]
            value = torch.as_tensor(value, dtype=torch.float32, device=self.device)
            new[name] = value.expand_as(target).clone()
            check_field(name, new[name])
        for name, value in new.items():
            getattr(self.body, name)[ids] = value
        self._write_embodiment(ids, values)

    def _write_embodiment(self, ids: torch.Tensor, names: Iterable[str]) -> None:
        names, b = set(names), self.body
        if "trunk_mass" in names:
            self.sim.set_trunk_mass(ids, b.trunk_mass[ids])
        if "joint_range" in names:
            self.sim.set_joint_ranges(
                ids, b.joint_range[ids], clamp_targets=self.cfg.clamp_targets_to_joint_range
            )
        if "torque_limit" in names:
            self.sim.set_torque_limits(ids, b.torque_limit[ids])
        if names & {"kp", "kd"}:
            self.sim.set_pd_gains(ids, b.kp[ids], b.kd[ids])
        if "friction" in names:
            self.sim.set_floor_friction(ids, b.friction[ids])
        if "gravity" in names:
            self.sim.set_gravity(ids, b.gravity[ids])
        self._description = None

    def push(self, env_ids: EnvIds, delta_v: Any) -> None:
        """Kick the trunk of ``env_ids`` by a world-frame velocity ``delta_v`` [k, 3] (m/s),
        each component within +-``MAX_PUSH``."""
        ids = self.env_ids(env_ids)
        dv = torch.as_tensor(delta_v, dtype=torch.float32, device=self.device)
        dv = dv.expand(len(ids), 3)
        check_tensor_range("push delta_v (m/s)", dv, -MAX_PUSH, MAX_PUSH)
        self.sim.push(ids, dv)

    def set_start_pose(self, env_ids: EnvIds, roll_pitch_yaw: Any) -> None:
        """Trunk orientation (roll, pitch, yaw) [k, 3] (rad) of ``env_ids`` at their next reset;
        roll and pitch within +-``MAX_START_TILT``."""
        ids = self.env_ids(env_ids)
        rpy = torch.as_tensor(roll_pitch_yaw, dtype=torch.float32, device=self.device)
        rpy = rpy.expand(len(ids), 3)
        check_tensor_range("start roll/pitch (rad)", rpy[:, :2], -MAX_START_TILT, MAX_START_TILT)
        check_tensor_range("start yaw (rad)", rpy[:, 2], -2 * torch.pi, 2 * torch.pi)
        self._init_rpy[ids] = rpy

    def start_pose(self) -> torch.Tensor:
        """(roll, pitch, yaw) [N, 3] each env starts its next episode with."""
        return self._init_rpy.clone()

    def set_penalty_scale(self, env_ids: EnvIds, scale: Any) -> None:
        """Factor in [0, 1] [k] on the negative reward terms of ``env_ids`` (a curriculum's)."""
        ids = self.env_ids(env_ids)
        s = torch.as_tensor(scale, dtype=torch.float32, device=self.device).expand(len(ids))
        check_tensor_range("penalty scale", s, 0.0, 1.0)
        self._penalty_scale[ids] = s

    def penalty_scale(self) -> torch.Tensor:
        """The penalty factor of every env [N]."""
        return self._penalty_scale.clone()
