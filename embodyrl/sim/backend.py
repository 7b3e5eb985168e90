"""The small interface every simulator backend implements.

The env talks to physics only through this interface, so a GPU backend (MuJoCo Warp,
with model fields batched per world) can replace the CPU one without touching the env.
All arrays are torch tensors on ``backend.device`` with a leading env dimension ``[N]``;
``env_ids`` is a 1-D long tensor naming the envs a call applies to.
"""

from __future__ import annotations

import abc

import torch


class SimBackend(abc.ABC):
    """Batched rigid-body simulation of N envs, each with its own embodiment."""

    num_envs: int
    nq: int
    nv: int
    nu: int
    n_substeps: int
    device: torch.device

    # ---------------------------------------------------------------- state
    @abc.abstractmethod
    def set_state(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """Overwrite the state of ``env_ids`` (time reset to zero) and recompute kinematics."""

    def reset_where(self, mask: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """:meth:`set_state` for the envs where ``mask`` [N] is set, from ``qpos`` [N, nq] and
        ``qvel`` [N, nv] given for every env. A device backend overrides it with masked
        writes (no host read); this default picks the rows on the host."""
        ids = mask.reshape(-1).nonzero()[:, 0]
        if len(ids):
            self.set_state(ids, qpos[ids], qvel[ids])

    @abc.abstractmethod
    def step(self, ctrl: torch.Tensor) -> None:
        """Advance every env by ``n_substeps`` physics steps holding ``ctrl`` [N, nu]."""

    @property
    @abc.abstractmethod
    def qpos(self) -> torch.Tensor:
        """Generalised positions after the last step, [N, nq]."""

    @property
    @abc.abstractmethod
    def qvel(self) -> torch.Tensor:
        """Generalised velocities after the last step, [N, nv]."""

    @property
    @abc.abstractmethod
    def sensordata(self) -> torch.Tensor:
        """Sensor readings of every substep of the last step, [N, n_substeps, nsensordata]."""

    @abc.abstractmethod
    def unstable(self) -> torch.Tensor:
        """Bool [N]: envs whose last step blew up (non-finite state or a solver reset)."""

    @abc.abstractmethod
    def state_dict(self) -> dict[str, torch.Tensor]:
        """Everything the future of the simulation depends on apart from the model
        parameters (which the env rewrites from its embodiment): tensors only."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore what :meth:`state_dict` returned (same number of envs)."""

    # ---------------------------------------------------------- embodiment
    @abc.abstractmethod
    def set_trunk_mass(self, env_ids: torch.Tensor, mass: torch.Tensor) -> None:
        """Set the trunk mass [k] (kg), scaling the trunk inertia by the same ratio."""

    @abc.abstractmethod
    def set_joint_ranges(
        self, env_ids: torch.Tensor, ranges: torch.Tensor, *, clamp_targets: bool = True
    ) -> None:
        """Set joint ranges [k, J, 2] (rad) as physical limits and, with ``clamp_targets``,
        as the clamp on PD targets too; without it the targets keep the joint's full
        mechanical range, so a target beyond the limit presses the joint against it."""

    @abc.abstractmethod
    def set_torque_limits(self, env_ids: torch.Tensor, limits: torch.Tensor) -> None:
        """Set actuator torque limits [k, J] (N m)."""

    @abc.abstractmethod
    def set_pd_gains(self, env_ids: torch.Tensor, kp: torch.Tensor, kd: torch.Tensor) -> None:
        """Set PD gains [k, J] of the position servos."""

    @abc.abstractmethod
    def set_floor_friction(self, env_ids: torch.Tensor, friction: torch.Tensor) -> None:
        """Set the sliding friction coefficient of the floor [k]."""

    @abc.abstractmethod
    def set_gravity(self, env_ids: torch.Tensor, gravity: torch.Tensor) -> None:
        """Set the gravity vector [k, 3] (m/s^2)."""

    @abc.abstractmethod
    def push(self, env_ids: torch.Tensor, delta_v: torch.Tensor) -> None:
        """Add a world-frame linear velocity kick [k, 3] (m/s) to the free base."""

    # ------------------------------------------------------------ inspection
    def env_model(self, env_id: int):
        """A ``mujoco.MjModel`` with env ``env_id``'s current parameters (for rendering).

        Backends without per-env ``MjModel`` objects may leave this unimplemented."""
        raise NotImplementedError(f"{type(self).__name__} does not expose per-env MjModels")
