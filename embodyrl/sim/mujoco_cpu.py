"""CPU backend: one ``MjModel`` per env, all envs stepped together on a thread pool.

TorchRL's ``MujocoEnv`` shares one model across its batch; here every env owns a model copy,
so each can carry its own embodiment (mass, joint ranges, gains, friction, gravity). The
envs are advanced by ``mujoco.rollout.Rollout``, whose persistent thread pool runs the
substeps in C with the GIL released; state and sensors come back as arrays, so the step
has no per-env Python loop. Embodiment setters loop over the envs they touch, which
happens at resets, not every step.
"""

from __future__ import annotations

import contextlib
import copy
import os
from collections.abc import Iterator

import mujoco
import numpy as np
import torch
from mujoco import rollout

from embodyrl.sim.backend import SimBackend

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
_TIME_QPOS = mujoco.mjtState.mjSTATE_TIME | mujoco.mjtState.mjSTATE_QPOS


def _ids(env_ids: torch.Tensor) -> np.ndarray:
    return env_ids.detach().cpu().numpy().astype(np.int64).reshape(-1)


def _np(x: torch.Tensor) -> np.ndarray:
    return x.detach().cpu().double().numpy()


class MujocoCpuBackend(SimBackend):
    """Per-env ``MjModel`` copies stepped with ``mujoco.rollout`` threads.

    Args:
        model: the nominal compiled model; its actuators must be position servos
            (``gainprm[0] = Kp``, ``biasprm = [0, -Kp, -Kd]``) in joint order.
        num_envs: N.
        n_substeps: physics steps per ``step`` call.
        trunk_body: name of the free-floating body whose mass and velocity are set.
        floor_geom: name of the floor geom whose friction is set.
        nthread: worker threads (defaults to the CPU count).
        max_joint_speed: a joint faster than this (rad/s) counts as a blow-up.
        max_base_speed: a free-base velocity component (linear m/s or angular rad/s) above
            this counts as a blow-up too.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        n_substeps: int = 4,
        *,
        trunk_body: str = "trunk",
        floor_geom: str = "floor",
        nthread: int | None = None,
        max_joint_speed: float = 200.0,
        max_base_speed: float = 100.0,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if n_substeps < 1:
            raise ValueError(f"n_substeps must be >= 1, got {n_substeps}")
        self.num_envs = int(num_envs)
        self.n_substeps = int(n_substeps)
        self.device = torch.device("cpu")
        self.nq, self.nv, self.nu = model.nq, model.nv, model.nu
        self.max_joint_speed = max_joint_speed
        self.max_base_speed = max_base_speed
        self._trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, trunk_body)
        self._floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, floor_geom)
        if self._trunk < 0 or self._floor < 0:
            raise ValueError(f"model lacks body {trunk_body!r} or geom {floor_geom!r}")
        self._joint_ids = model.actuator_trnid[:, 0].copy()
        self._ctrlrange0 = model.actuator_ctrlrange.copy()  # the full mechanical ranges
        self._trunk_mass0 = float(model.body_mass[self._trunk])
        self._trunk_inertia0 = model.body_inertia[self._trunk].copy()

        self.models = [copy.copy(model) for _ in range(self.num_envs)]
        nthread = nthread or os.cpu_count() or 1
        self._datas = [mujoco.MjData(model) for _ in range(nthread)]
        self._runner = rollout.Rollout(nthread=nthread)

        self._nstate = mujoco.mj_stateSize(model, _FULL)
        self._qpos_at = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)
        self._qvel_at = mujoco.mj_stateSize(model, _TIME_QPOS)
        self._state = np.zeros((self.num_envs, self._nstate))
        self._out_state = np.zeros((self.num_envs, self.n_substeps, self._nstate))
        self._out_sensor = np.zeros((self.num_envs, self.n_substeps, model.nsensordata))
        self._ctrl = np.zeros((self.num_envs, self.n_substeps, self.nu))
        self._dt = float(model.opt.timestep)
        self._unstable = torch.zeros(self.num_envs, dtype=torch.bool)
        self._recording: list[tuple[np.ndarray, np.ndarray]] | None = None

        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        mujoco.mj_getState(model, data, self._state[0], _FULL)
        self._state[:] = self._state[0]
        self._out_state[:, -1] = self._state

    # ---------------------------------------------------------------- state
    def set_state(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        ids = _ids(env_ids)
        self._state[ids, 0] = 0.0
        self._state[ids, self._qpos_at : self._qpos_at + self.nq] = _np(qpos)
        self._state[ids, self._qvel_at : self._qvel_at + self.nv] = _np(qvel)
        self._out_state[ids, -1] = self._state[ids]
        self._out_sensor[ids] = 0.0
        self._unstable[torch.as_tensor(ids)] = False

    def step(self, ctrl: torch.Tensor) -> None:
        self._ctrl[:] = _np(ctrl)[:, None, :]
        if self._recording is not None:
            self._recording.append((self._state.copy(), self._ctrl.copy()))
        self._rollout(self._state, self._ctrl)
        final = self._out_state[:, -1]
        expected_time = self._state[:, 0] + self.n_substeps * self._dt
        qvel = final[:, self._qvel_at : self._qvel_at + self.nv]
        bad = ~np.isfinite(final).all(axis=1)
        # MuJoCo resets a diverging MjData to qpos0 (time 0) with a warning: catch that too.
        bad |= np.abs(final[:, 0] - expected_time) > 0.5 * self._dt
        speed = np.abs(np.nan_to_num(qvel, nan=np.inf))
        bad |= speed[:, 6:].max(axis=1) > self.max_joint_speed
        bad |= speed[:, :6].max(axis=1) > self.max_base_speed
        self._unstable = torch.from_numpy(bad)
        self._state[:] = final

    def _rollout(self, state: np.ndarray, ctrl: np.ndarray) -> None:
        """The physics alone: ``n_substeps`` steps of every env from ``state`` under ``ctrl``
        into the output buffers (``mujoco.rollout`` restarts the solver's warm start at every
        call, so ``state`` determines the result)."""
        self._runner.rollout(
            self.models,
            self._datas,
            state,
            ctrl,
            skip_checks=True,
            nstep=self.n_substeps,
            state=self._out_state,
            sensordata=self._out_sensor,
        )

    # ------------------------------------------------------- record and replay
    @contextlib.contextmanager
    def recording(self) -> Iterator[list[tuple[np.ndarray, np.ndarray]]]:
        """Record (start state, controls) of every :meth:`step` inside the block, for
        :meth:`replay` (benchmarks: the bare physics cost of exactly the same steps)."""
        calls: list[tuple[np.ndarray, np.ndarray]] = []
        self._recording = calls
        try:
            yield calls
        finally:
            self._recording = None

    def replay(self, calls: list[tuple[np.ndarray, np.ndarray]]) -> None:
        """Rerun recorded steps' physics only (the env's state is left as it was)."""
        state, sensors = self._out_state.copy(), self._out_sensor.copy()
        for start, ctrl in calls:
            self._rollout(start, ctrl)
        self._out_state[:], self._out_sensor[:] = state, sensors

    # ------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, torch.Tensor]:
        """Full physics state per env (``mjSTATE_FULLPHYSICS``: time, qpos, qvel, act, ...)
        and the last step's sensors and blow-up flags."""
        return {
            "physics": torch.from_numpy(self._state.copy()),
            "sensordata": torch.from_numpy(self._out_sensor.copy()),
            "unstable": self._unstable.clone(),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        physics = state["physics"].detach().cpu().numpy()
        if physics.shape != self._state.shape:
            raise ValueError(
                f"physics state of shape {physics.shape} does not fit this backend's "
                f"{self._state.shape} (envs x mjSTATE_FULLPHYSICS size)"
            )
        self._state[:] = physics
        self._out_state[:, -1] = physics
        self._out_sensor[:] = state["sensordata"].detach().cpu().numpy()
        self._unstable = state["unstable"].clone().to(torch.bool)

    @property
    def qpos(self) -> torch.Tensor:
        q = self._state[:, self._qpos_at : self._qpos_at + self.nq]
        return torch.from_numpy(q.astype(np.float32))

    @property
    def qvel(self) -> torch.Tensor:
        v = self._state[:, self._qvel_at : self._qvel_at + self.nv]
        return torch.from_numpy(v.astype(np.float32))

    @property
    def sensordata(self) -> torch.Tensor:
        return torch.from_numpy(self._out_sensor.astype(np.float32))

    def unstable(self) -> torch.Tensor:
        return self._unstable.clone()

    # ---------------------------------------------------------- embodiment
    def env_model(self, env_id: int) -> mujoco.MjModel:
        if not 0 <= int(env_id) < self.num_envs:
            raise IndexError(f"env_id {env_id} is out of range for {self.num_envs} envs")
        return self.models[int(env_id)]

    def set_trunk_mass(self, env_ids: torch.Tensor, mass: torch.Tensor) -> None:
        b = self._trunk
        for i, m in zip(_ids(env_ids), _np(mass).reshape(-1), strict=True):
            self.models[i].body_mass[b] = m
            self.models[i].body_inertia[b] = self._trunk_inertia0 * (m / self._trunk_mass0)

    def set_joint_ranges(
        self, env_ids: torch.Tensor, ranges: torch.Tensor, *, clamp_targets: bool = True
    ) -> None:
        r = _np(ranges)
        for i, rng in zip(_ids(env_ids), r, strict=True):
            self.models[i].jnt_range[self._joint_ids] = rng
            self.models[i].actuator_ctrlrange[:] = rng if clamp_targets else self._ctrlrange0

    def set_torque_limits(self, env_ids: torch.Tensor, limits: torch.Tensor) -> None:
        lim = _np(limits)
        for i, tau in zip(_ids(env_ids), lim, strict=True):
            self.models[i].actuator_forcerange[:, 0] = -tau
            self.models[i].actuator_forcerange[:, 1] = tau

    def set_pd_gains(self, env_ids: torch.Tensor, kp: torch.Tensor, kd: torch.Tensor) -> None:
        for i, p, d in zip(_ids(env_ids), _np(kp), _np(kd), strict=True):
            m = self.models[i]
            m.actuator_gainprm[:, 0] = p
            m.actuator_biasprm[:, 1] = -p
            m.actuator_biasprm[:, 2] = -d

    def set_floor_friction(self, env_ids: torch.Tensor, friction: torch.Tensor) -> None:
        for i, mu in zip(_ids(env_ids), _np(friction).reshape(-1), strict=True):
            self.models[i].geom_friction[self._floor, 0] = mu

    def set_gravity(self, env_ids: torch.Tensor, gravity: torch.Tensor) -> None:
        for i, g in zip(_ids(env_ids), _np(gravity), strict=True):
            self.models[i].opt.gravity[:] = g

    def push(self, env_ids: torch.Tensor, delta_v: torch.Tensor) -> None:
        ids = _ids(env_ids)
        self._state[ids, self._qvel_at : self._qvel_at + 3] += _np(delta_v)
