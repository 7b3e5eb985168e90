"""Warp backend: N worlds of one MuJoCo Warp (MJWarp) model, model fields batched per world.

Every embodiment field the env sets (trunk mass and inertia, joint and control ranges, force
ranges, PD gains, floor friction, gravity) is a model array with a leading world dimension,
so each world keeps its own body, as each ``MjModel`` copy does in
:class:`~embodyrl.sim.MujocoCpuBackend`. Model and data arrays are shared with torch through
``wp.to_torch`` (no copies); the env reads and writes them with torch ops on
``backend.device``. On CUDA the substeps of one control step are one captured CUDA graph on a
side stream ordered against torch's current stream. Warp's CPU device runs the same kernels
single-threaded (tests, small N). Needs the ``warp`` extra (``pip install -e .[warp]``).
"""

from __future__ import annotations

import copy

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from embodyrl.sim.backend import SimBackend

#: Model fields given a leading world dimension (opt.gravity is batched separately).
BATCHED_FIELDS = (
    "body_mass",
    "body_inertia",
    "jnt_range",
    "actuator_ctrlrange",
    "actuator_forcerange",
    "actuator_gainprm",
    "actuator_biasprm",
    "geom_friction",
)
#: Per-world overflow bits that make a world's step wrong: a bad qacc (NaN, inf, huge; where
#: MuJoCo's C engine resets the data) or more constraint rows than ``njmax``.
_BLOWUP_BITS = int(mjw.OverflowType.BADQACC | mjw.OverflowType.NEFC)
#: Overflows printed from the kernels: lost constraints or contacts and bad accelerations;
#: not the solver's iteration caps, which the Go2 model sets low on purpose (model.py).
_WARN_BITS = _BLOWUP_BITS | int(mjw.OverflowType.BROADPHASE | mjw.OverflowType.NARROWPHASE)


@wp.kernel
def _store_substep(src: wp.array2d(dtype=float), dst: wp.array3d(dtype=float), substep: int):
    """dst[world, substep, :] = src[world, :] (the sensors of one substep)."""
    world, k = wp.tid()
    dst[world, substep, k] = src[world, k]


def torch_device_of(device: wp.context.Device) -> torch.device:
    """The torch device of Warp device ``device``."""
    return torch.device("cpu") if device.is_cpu else torch.device(f"cuda:{device.ordinal}")


class MujocoWarpBackend(SimBackend):
    """N MJWarp worlds with per-world embodiment fields.

    Args:
        model: the nominal compiled model; position-servo actuators in joint order (as for
            :class:`~embodyrl.sim.MujocoCpuBackend`).
        num_envs: N (worlds).
        n_substeps: physics steps per ``step`` call.
        device: Warp device the physics runs on, ``"cpu"`` or ``"cuda"`` / ``"cuda:K"``.
        torch_device: where the tensors the backend returns live (``backend.device``);
            default: the Warp device, and then nothing is copied. Another device (a CPU env
            over CUDA physics) gets one copy of state and sensors per read.
        trunk_body, floor_geom: names of the free trunk body and the floor geom.
        max_joint_speed, max_base_speed: blow-up thresholds (as for the CPU backend).
        nconmax: contacts allocated per world; njmax: constraint rows per world (the Go2
            needs 12 limit + 12 friction-loss rows and 4 per pyramidal contact).
        cuda_graph: capture the substeps as a CUDA graph (CUDA only; default on there).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        n_substeps: int = 4,
        *,
        device: str = "cpu",
        torch_device: str | torch.device | None = None,
        trunk_body: str = "trunk",
        floor_geom: str = "floor",
        max_joint_speed: float = 200.0,
        max_base_speed: float = 100.0,
        nconmax: int = 48,
        njmax: int = 224,
        cuda_graph: bool | None = None,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if n_substeps < 1:
            raise ValueError(f"n_substeps must be >= 1, got {n_substeps}")
        self._trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, trunk_body)
        self._floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, floor_geom)
        if self._trunk < 0 or self._floor < 0:
            raise ValueError(f"model lacks body {trunk_body!r} or geom {floor_geom!r}")
        try:
            self._wp_device = wp.get_device(device)
        except (RuntimeError, ValueError) as err:
            raise ValueError(
                f"Warp device {device!r} is not available ({err}); allowed: 'cpu', 'cuda', "
                f"'cuda:K' on a machine with an NVIDIA GPU"
            ) from None
        self.num_envs, self.n_substeps = int(num_envs), int(n_substeps)
        self.nq, self.nv, self.nu = model.nq, model.nv, model.nu
        self._sim_device = torch_device_of(self._wp_device)
        self.device = torch.device(torch_device) if torch_device else self._sim_device
        self.max_joint_speed, self.max_base_speed = max_joint_speed, max_base_speed
        self._nominal = copy.copy(model)
        on_sim = dict(device=self._sim_device, dtype=torch.float32)
        self._joint_ids = torch.as_tensor(
            model.actuator_trnid[:, 0], device=self._sim_device
        ).long()
        self._ctrlrange0 = torch.as_tensor(model.actuator_ctrlrange, **on_sim)
        self._trunk_mass0 = float(model.body_mass[self._trunk])
        self._trunk_inertia0 = torch.as_tensor(model.body_inertia[self._trunk], **on_sim)
        self._use_graph = self._wp_device.is_cuda if cuda_graph is None else bool(cuda_graph)
        self._graph = None
        self._steps = 0
        n = self.num_envs
        with wp.ScopedDevice(self._wp_device):
            self._m = mjw.put_model(model, batch_sizes={f: n for f in BATCHED_FIELDS})
            self._m.opt.warn_overflow = _WARN_BITS
            self._m.opt.gravity = wp.array(np.tile(model.opt.gravity, (n, 1)), dtype=wp.vec3)
            self._d = mjw.make_data(model, nworld=n, nconmax=nconmax, njmax=njmax)
            self._sensor_wp = wp.zeros((n, self.n_substeps, model.nsensordata), dtype=float)
        self._stream = self._wp_stream = None
        if self._wp_device.is_cuda:  # a side stream, known to both torch and Warp
            self._stream = torch.cuda.Stream(self._sim_device)
            self._wp_stream = wp.stream_from_torch(self._stream)
        m, d = self._m, self._d
        # Zero-copy torch views of the model fields and the state (float32 on self.device).
        self._model = {f: wp.to_torch(getattr(m, f)) for f in BATCHED_FIELDS}
        self._model["gravity"] = wp.to_torch(m.opt.gravity)
        self._time, self._qpos, self._qvel = (wp.to_torch(a) for a in (d.time, d.qpos, d.qvel))
        self._warmstart, self._ctrl = wp.to_torch(d.qacc_warmstart), wp.to_torch(d.ctrl)
        self._overflow = wp.to_torch(d.overflow)
        self._sensors = wp.to_torch(self._sensor_wp)
        self._unstable = torch.zeros(n, dtype=torch.bool, device=self._sim_device)

    # ---------------------------------------------------------------- helpers
    def _ids(self, env_ids: torch.Tensor) -> torch.Tensor:
        return env_ids.reshape(-1).to(self._sim_device, torch.long)

    def _put(self, x: torch.Tensor) -> torch.Tensor:
        return x.detach().to(self._sim_device, torch.float32)

    def _out(self, x: torch.Tensor) -> torch.Tensor:
        """A copy of ``x`` on ``self.device`` (callers may keep it across steps)."""
        return x.clone() if self.device == self._sim_device else x.to(self.device)

    def _substeps(self) -> None:
        """``n_substeps`` MJWarp steps, the sensors of each stored in its slot."""
        shape = (self.num_envs, self._d.sensordata.shape[1])
        for s in range(self.n_substeps):
            mjw.step(self._m, self._d)
            wp.launch(_store_substep, dim=shape, inputs=[self._d.sensordata, self._sensor_wp, s])

    def _launch(self) -> None:
        """Run :meth:`_substeps` (captured as a CUDA graph after the first, eager call)."""
        if not self._use_graph:
            self._substeps()
        elif self._graph is not None:
            wp.capture_launch(self._graph)
        elif self._steps == 0:
            self._substeps()  # loads every kernel module before any capture
        else:
            with wp.ScopedCapture() as capture:
                self._substeps()
            self._graph = capture.graph
            wp.capture_launch(self._graph)

    # ---------------------------------------------------------------- state
    def set_state(self, env_ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        ids = self._ids(env_ids)
        self._qpos[ids] = self._put(qpos)
        self._qvel[ids] = self._put(qvel)
        self._time[ids] = 0.0
        self._warmstart[ids] = 0.0  # a blown-up world may have left NaN here
        self._sensors[ids] = 0.0
        self._unstable[ids] = False

    def reset_where(self, mask: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor) -> None:
        """:meth:`set_state` of the worlds in ``mask`` as masked writes (no host read)."""
        m = mask.reshape(-1).to(self._sim_device)
        rows = m.unsqueeze(-1)
        self._qpos.copy_(torch.where(rows, self._put(qpos), self._qpos))
        self._qvel.copy_(torch.where(rows, self._put(qvel), self._qvel))
        self._time.masked_fill_(m, 0.0)
        self._warmstart.masked_fill_(rows, 0.0)
        self._sensors.masked_fill_(rows.unsqueeze(-1), 0.0)
        self._unstable = self._unstable & ~m

    def step(self, ctrl: torch.Tensor) -> None:
        if self._stream is None:
            self._ctrl.copy_(ctrl.detach())
            self._overflow.zero_()
            with wp.ScopedDevice(self._wp_device):
                self._launch()
        else:
            caller = torch.cuda.current_stream(self._sim_device)
            self._stream.wait_stream(caller)
            with torch.cuda.stream(self._stream), wp.ScopedStream(self._wp_stream):
                self._ctrl.copy_(ctrl.detach())
                self._overflow.zero_()
                self._launch()
            caller.wait_stream(self._stream)
        self._steps += 1
        self._unstable = self._blown_up()

    def _blown_up(self) -> torch.Tensor:
        """Non-finite state, a bad qacc or constraint overflow, or a runaway joint or base."""
        finite = torch.isfinite(self._qpos).all(1) & torch.isfinite(self._qvel).all(1)
        speed = torch.nan_to_num(self._qvel.abs(), nan=torch.inf)
        bad = ~finite | ((self._overflow & _BLOWUP_BITS) != 0)
        bad |= speed[:, 6:].amax(1) > self.max_joint_speed
        return bad | (speed[:, :6].amax(1) > self.max_base_speed)

    @property
    def qpos(self) -> torch.Tensor:
        return self._out(self._qpos)

    @property
    def qvel(self) -> torch.Tensor:
        return self._out(self._qvel)

    @property
    def sensordata(self) -> torch.Tensor:
        return self._out(self._sensors)

    def unstable(self) -> torch.Tensor:
        return self._out(self._unstable)

    # ------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, torch.Tensor]:
        """Time, qpos, qvel, the solver's warm start, ctrl, the last step's sensors and
        blow-up flags, per world (MJWarp's ``qacc_warmstart`` carries over between steps)."""
        return {
            "time": self._time.clone(),
            "qpos": self.qpos,
            "qvel": self.qvel,
            "qacc_warmstart": self._warmstart.clone(),
            "ctrl": self._ctrl.clone(),
            "sensordata": self.sensordata,
            "unstable": self.unstable(),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        targets = {
            "time": self._time,
            "qpos": self._qpos,
            "qvel": self._qvel,
            "qacc_warmstart": self._warmstart,
            "ctrl": self._ctrl,
            "sensordata": self._sensors,
        }
        missing = sorted(set(targets) - set(state))
        if missing:
            raise ValueError(f"Warp backend state lacks {missing} (a CPU backend's state?)")
        for name, target in targets.items():
            if tuple(state[name].shape) != tuple(target.shape):
                raise ValueError(
                    f"Warp backend state {name!r} of shape {tuple(state[name].shape)} does not "
                    f"fit this backend's {tuple(target.shape)}"
                )
        for name, target in targets.items():
            target.copy_(self._put(state[name]))
        self._unstable = state["unstable"].to(self._sim_device, torch.bool).clone()

    # ---------------------------------------------------------- embodiment
    def set_trunk_mass(self, env_ids: torch.Tensor, mass: torch.Tensor) -> None:
        ids, mass = self._ids(env_ids), self._put(mass).reshape(-1)
        self._model["body_mass"][ids, self._trunk] = mass
        ratio = (mass / self._trunk_mass0).unsqueeze(-1)
        self._model["body_inertia"][ids, self._trunk] = self._trunk_inertia0 * ratio

    def set_joint_ranges(
        self, env_ids: torch.Tensor, ranges: torch.Tensor, *, clamp_targets: bool = True
    ) -> None:
        ids, ranges = self._ids(env_ids), self._put(ranges)
        jnt = self._model["jnt_range"]
        jnt[ids.unsqueeze(-1), self._joint_ids] = ranges
        ctrl = ranges if clamp_targets else self._ctrlrange0.expand_as(ranges)
        self._model["actuator_ctrlrange"][ids] = ctrl

    def set_torque_limits(self, env_ids: torch.Tensor, limits: torch.Tensor) -> None:
        ids, tau = self._ids(env_ids), self._put(limits)
        self._model["actuator_forcerange"][ids] = torch.stack([-tau, tau], dim=-1)

    def set_pd_gains(self, env_ids: torch.Tensor, kp: torch.Tensor, kd: torch.Tensor) -> None:
        ids, kp, kd = self._ids(env_ids), self._put(kp), self._put(kd)
        self._model["actuator_gainprm"][ids, :, 0] = kp
        self._model["actuator_biasprm"][ids, :, 1] = -kp
        self._model["actuator_biasprm"][ids, :, 2] = -kd

    def set_floor_friction(self, env_ids: torch.Tensor, friction: torch.Tensor) -> None:
        ids = self._ids(env_ids)
        self._model["geom_friction"][ids, self._floor, 0] = self._put(friction).reshape(-1)

    def set_gravity(self, env_ids: torch.Tensor, gravity: torch.Tensor) -> None:
        self._model["gravity"][self._ids(env_ids)] = self._put(gravity)

    def push(self, env_ids: torch.Tensor, delta_v: torch.Tensor) -> None:
        ids = self._ids(env_ids)
        self._qvel[ids, :3] += self._put(delta_v)

    # ------------------------------------------------------------ inspection
    def env_model(self, env_id: int) -> mujoco.MjModel:
        """A new ``MjModel`` carrying world ``env_id``'s current fields (rendering, checks)."""
        if not 0 <= int(env_id) < self.num_envs:
            raise IndexError(f"env_id {env_id} is out of range for {self.num_envs} envs")
        out = copy.copy(self._nominal)
        for name, value in self._model.items():
            target = out.opt.gravity if name == "gravity" else getattr(out, name)
            target[:] = value[int(env_id)].double().cpu().numpy().reshape(target.shape)
        return out


__all__ = ["BATCHED_FIELDS", "MujocoWarpBackend", "torch_device_of"]
