"""``Go2Env``: batched Unitree Go2 velocity tracking as a TorchRL ``EnvBase``.

Every env carries its own embodiment (:class:`~embodyrl.envs.body.Embodiment`), written into
its own simulator model; the observation reports it as the normalised description the URMA
policy conditions on (keys in ``docs/interfaces.md``, names in :mod:`embodyrl.keys`).
Transforms, evaluation and benchmarks use its public methods, never the attributes: the body
interventions (:mod:`embodyrl.envs.interventions`) and the readers below.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import mujoco
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from embodyrl import keys
from embodyrl.envs import observation as obs
from embodyrl.envs.body import FIELDS, Embodiment
from embodyrl.envs.checks import check_count
from embodyrl.envs.commands import CommandSampler
from embodyrl.envs.config import Go2EnvConfig
from embodyrl.envs.description import describe, joint_structure
from embodyrl.envs.interventions import BodyInterventionsMixin
from embodyrl.envs.kinematics import from_roll_pitch_yaw, rotate_inverse, wrap_angle, yaw_of
from embodyrl.envs.noise import SensorNoise
from embodyrl.envs.physics import physics_state
from embodyrl.envs.resume import EnvStateMixin
from embodyrl.envs.rewards import (
    StepState,
    active,
    check_reward_config,
    compute_rewards,
    unweighted_terms,
)
from embodyrl.envs.sync_free import SyncFreeMixin, env_device, resolve_sync_free
from embodyrl.robots.go2 import build_model
from embodyrl.robots.go2 import constants as go2
from embodyrl.sim import SimBackend
from embodyrl.sim.factory import make_backend


def _sensor_columns(model: mujoco.MjModel, names: Iterable[str], device) -> torch.Tensor:
    """First sensordata column of each named sensor (on ``device``)."""
    cols = [int(model.sensor(n).adr[0]) for n in names]
    return torch.tensor(cols, dtype=torch.long, device=device)


class Go2Env(BodyInterventionsMixin, EnvStateMixin, SyncFreeMixin, EnvBase):
    """N Unitree Go2 robots tracking velocity commands at 50 Hz.

    Args:
        num_envs: batch size N.
        seed: seed of the env's generator (commands, resets, sensor noise); ``None`` draws one.
        cfg: task configuration (defaults: :class:`Go2EnvConfig`).
        backend: a ready simulator backend; by default the one ``cfg.backend`` names
            (:func:`embodyrl.sim.factory.make_backend`) over
            :func:`embodyrl.robots.go2.build_model`.
        nthread: worker threads of the default backend (default: all cores).
        device: where the env's tensors (state, outputs, specs) live; default: the
            simulator's (``cfg.warp_device`` for ``backend=warp``, else the CPU), so that
            nothing is copied between them (:func:`~embodyrl.envs.sync_free.env_device`).

    Every method taking ``env_ids`` accepts int indices (list, ndarray, tensor), a bool mask
    of length N, or None for all envs (:func:`embodyrl.envs.checks.env_ids`).

    The env keeps its own per-env step counter (not TorchRL's ``StepCounter``): truncation,
    change schedules and exact resume all need it inside the env, before any transform runs.
    """

    batch_locked = True

    def __init__(
        self,
        num_envs: int = 1,
        seed: int | None = None,
        cfg: Go2EnvConfig | None = None,
        *,
        backend: SimBackend | None = None,
        nthread: int | None = None,
        device: str | torch.device | None = None,
    ) -> None:
        num_envs = check_count("num_envs", num_envs)
        cfg = cfg or Go2EnvConfig()
        cfg.check()  # again: fields may have been edited since construction
        check_reward_config(cfg.rewards)
        device = env_device(cfg, backend, device)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.cfg = cfg
        self.num_envs = num_envs
        #: True: every step is device ops only (masked updates, no host read; docs/gpu.md).
        self.sync_free = resolve_sync_free(cfg.sync_free, self.device)
        model = build_model()
        self.sim = backend or make_backend(
            cfg.backend,
            model,
            num_envs,
            cfg.n_substeps,
            nthread=nthread,
            warp_device=cfg.warp_device,
            torch_device=self.device,
        )
        self.dt = float(model.opt.timestep) * cfg.n_substeps
        dev = self.device
        self.commands = CommandSampler(cfg.commands, device=dev)
        self._structure = joint_structure(model).to(dev)
        self._torque_cols = _sensor_columns(model, (f"{j}_torque" for j in go2.JOINT_NAMES), dev)
        feet = (f"{leg}_foot_contact" for leg in go2.LEG_NAMES)
        self._foot_cols = _sensor_columns(model, feet, dev)
        self._collision_cols = _sensor_columns(
            model,
            ["trunk_contact"]
            + [f"{leg}_{part}_contact" for leg in go2.LEG_NAMES for part in ("hip", "thigh")],
            dev,
        )

        n, j, f = num_envs, go2.NUM_JOINTS, len(go2.LEG_NAMES)
        self.num_joints = j
        self.body = Embodiment.go2(n, friction=cfg.floor_friction, device=dev)
        self._all_ids = torch.arange(n, device=dev)
        self._gravity_dir = torch.tensor([0.0, 0.0, -1.0], device=dev).expand(n, 3)
        self.command = torch.zeros(n, 3, device=dev)
        self._blowups = torch.zeros((), dtype=torch.long, device=dev)  # see blowup_count
        self._init_rpy = torch.zeros(n, 3, device=dev)  # orientation at the next reset (rpy)
        self._penalty_scale = torch.ones(n, device=dev)  # curriculum factor on the penalties
        self._prev_action = torch.zeros(n, j, device=dev)
        self._step_count = torch.zeros(n, dtype=torch.long, device=dev)
        self._air_time = torch.zeros(n, f, device=dev)
        self._heading_target = torch.zeros(n, device=dev)  # the heading the command integrates to
        self._foot_contact = torch.zeros(n, f, dtype=torch.bool, device=dev)
        self._description: tuple[torch.Tensor, torch.Tensor] | None = None
        self._command_scale = torch.tensor(cfg.obs_scales.command, dtype=torch.float32, device=dev)
        self._rng = torch.Generator(device=dev)
        self._noise = SensorNoise(cfg.sensor_noise, j, device=dev)
        self._make_specs()
        self.set_seed(seed if seed is not None else int(torch.randint(0, 2**31 - 1, ()).item()))
        self._write_embodiment(self._all_ids, FIELDS)

    @property
    def blowup_count(self) -> int:
        """Envs reset after a physics blow-up since construction (counted on the device:
        reading it is a host read)."""
        return int(self._blowups)

    @blowup_count.setter
    def blowup_count(self, value: int) -> None:
        self._blowups.fill_(int(value))

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        n, j, f = self.num_envs, self.num_joints, len(go2.LEG_NAMES)
        self.observation_spec = obs.observation_spec(
            n, j, f, active(self.cfg.rewards), self.cfg.privileged_heading
        )
        clip = self.cfg.action_clip
        self.action_spec = Bounded(-clip, clip, shape=(n, j), dtype=torch.float32)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32)
        flag = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool)  # noqa: E731
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,))

    def _set_seed(self, seed: int | None) -> None:
        self._rng.manual_seed(int(seed) if seed is not None else 0)

    # -------------------------------------------------------------- public API
    def step_counter(self) -> torch.Tensor:
        """Steps each env has taken in its current episode [N] (long)."""
        return self._step_count.clone()

    def description(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Current (joint description [N, J, 13], body description [N, 1])."""
        if self._description is None:
            self._description = describe(self.body, self._structure)
        return self._description

    def physics_state(self) -> TensorDict:
        """Noise-free truth of every env now, physical units (fields in docs/env.md)."""
        return physics_state(self.sim, self._torque_cols, self.batch_size)

    def render_state(self, env_id: int) -> tuple[mujoco.MjModel, Any]:
        """(the env's ``MjModel`` with its embodiment, its qpos as float64 ndarray), for a
        renderer to draw env ``env_id`` as it is now."""
        i = int(self.env_ids(env_id)[0])
        return self.sim.env_model(i), self.sim.qpos[i].double().cpu().numpy()

    def unweighted_reward_terms(
        self, terms: TensorDictBase | dict[str, torch.Tensor], penalty_scale=None
    ) -> dict[str, torch.Tensor]:
        """Raw values of ``("reward_terms", name)`` entries (see :func:`unweighted_terms`)."""
        return unweighted_terms(terms, self.cfg.rewards, self.dt, penalty_scale)

    # ------------------------------------------------------------------ reset
    def _start_state(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(qpos, qvel) the envs ``ids`` start an episode in."""
        k = len(ids)
        qpos = torch.zeros(k, self.sim.nq, device=self.device)
        qpos[:, 2] = go2.STANDING_HEIGHT + self.cfg.init_height_clearance
        qpos[:, 3:7] = from_roll_pitch_yaw(self._init_rpy[ids])
        qpos[:, 7:] = self.body.nominal[ids]
        return qpos, torch.zeros(k, self.sim.nv, device=self.device)

    def _reset_envs(self, ids: torch.Tensor) -> None:
        k = len(ids)
        if k == 0:
            return
        self.sim.set_state(ids, *self._start_state(ids))
        self.command[ids] = self.commands.sample(k, self._rng)
        self._heading_target[ids] = wrap_angle(self._init_rpy[ids, 2])
        self._prev_action[ids] = 0.0
        self._step_count[ids] = 0
        self._air_time[ids] = 0.0
        self._foot_contact[ids] = False

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get(keys.RESET, None)
        if self.sync_free:
            every = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
            self._reset_where(every if mask is None else mask.reshape(-1))
        else:
            ids = self._all_ids if mask is None else mask.reshape(-1).nonzero()[:, 0]
            self._reset_envs(ids)
        zeros = torch.zeros(self.num_envs, 1, dtype=torch.bool, device=self.device)
        terms = {
            k: torch.zeros(self.num_envs, 1, device=self.device)
            for k in self.observation_spec[keys.REWARD_TERMS]
        }
        out = self._observe(self._kinematics(), zeros, terms)
        out.update(
            {keys.DONE: zeros, keys.TERMINATED: zeros.clone(), keys.TRUNCATED: zeros.clone()}
        )
        return out

    # ------------------------------------------------------------------- step
    def _kinematics(self) -> dict[str, torch.Tensor]:
        qpos, qvel = self.sim.qpos, self.sim.qvel
        quat = qpos[:, 3:7]
        return {
            "height": qpos[:, 2],
            "q": qpos[:, 7:],
            "qdot": qvel[:, 6:],
            "lin_vel": rotate_inverse(quat, qvel[:, :3]),
            "ang_vel": qvel[:, 3:6],  # MuJoCo reports the free joint's angular velocity locally
            "projected_gravity": rotate_inverse(quat, self._gravity_dir),
        }

    def step(self, tensordict: TensorDictBase) -> TensorDictBase:
        """TorchRL's ``step``, with a wrong action shape named before its batch-size check."""
        action = tensordict.get(keys.ACTION, None)
        if isinstance(action, torch.Tensor):
            self._check_action_shape(action)
        return super().step(tensordict)

    def _check_action_shape(self, action: torch.Tensor) -> None:
        expected = (self.num_envs, self.num_joints)
        if tuple(action.shape) != expected:
            raise ValueError(f"action has shape {tuple(action.shape)}, expected {expected}")

    def _check_action(self, action: torch.Tensor) -> torch.Tensor | None:
        """Raise on a bad action; sync-free, return the envs [N] whose action is not finite
        instead (the step zeroes it and resets those envs as blown up: no host read)."""
        self._check_action_shape(action)
        if not action.dtype.is_floating_point:
            raise TypeError(f"action must be a real floating tensor, got dtype {action.dtype}")
        finite = torch.isfinite(action).all(-1)
        if self.sync_free:
            return ~finite
        if not bool(finite.all()):
            bad = (~finite).nonzero()[:, 0].tolist()
            raise ValueError(f"action contains NaN or inf in envs {bad[:10]}")
        return None

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(keys.ACTION)
        bad_action = self._check_action(action)
        clip = self.cfg.action_clip
        action = action.to(torch.float32).clamp(-clip, clip)
        if bad_action is not None:
            action = action.masked_fill(bad_action.unsqueeze(-1), 0.0)
        self.sim.step(self.body.nominal + self.cfg.action_scale * action)

        kin = self._kinematics()
        sensors = self.sim.sensordata
        contact = (sensors[:, :, self._foot_cols] > 0).any(1)
        first_contact = contact & ~self._foot_contact
        self._air_time += self.dt
        yaw = yaw_of(self.sim.qpos[:, 3:7])
        self._heading_target = wrap_angle(self._heading_target + self.command[:, 2] * self.dt)
        state = StepState(
            **kin,
            command=self.command,
            torque=sensors[:, -1, self._torque_cols],
            nominal=self.body.nominal,
            joint_range=self.body.joint_range,
            torque_limit=self.body.torque_limit,
            velocity_limit=self.body.velocity_limit,
            action=action,
            prev_action=self._prev_action,
            first_contact=first_contact,
            air_time=self._air_time,
            heading_error=self._heading_error(yaw),
        )
        reward, terms = compute_rewards(state, self.cfg.rewards, self.dt, self._penalty_scale)
        self._air_time = self._air_time * ~contact
        self._foot_contact = contact
        self._prev_action = action
        self._step_count += 1

        collided = (sensors[:, :, self._collision_cols] > 0).any(2).any(1)
        fell = (-kin["projected_gravity"][:, 2] < self.cfg.fall_tilt_cos) | (
            kin["height"] < self.cfg.fall_height
        )
        terminated = collided | fell
        if self.cfg.terminate_above_joint_speed is not None:
            terminated |= kin["qdot"].abs().amax(-1) > self.cfg.terminate_above_joint_speed
        truncated = self._step_count >= self.cfg.episode_length
        resample = self.commands.resample_mask(self.num_envs, self._rng)
        if self.sync_free:
            self._resample_where(resample, yaw)
        elif bool(resample.any()):
            self.command[resample] = self.commands.sample(int(resample.sum()), self._rng)
            self._heading_target[resample] = yaw[resample]  # a new command, a new heading

        blowup = self.sim.unstable()
        if bad_action is not None:
            blowup = blowup | bad_action
        if self.sync_free or bool(blowup.any()):
            kin, reward, terms = self._recover(blowup, reward, terms)
            terminated, truncated = terminated & ~blowup, truncated | blowup

        out = self._observe(
            kin, blowup.unsqueeze(-1), {k: v.unsqueeze(-1) for k, v in terms.items()}
        )
        out.update(
            {
                keys.REWARD: reward.unsqueeze(-1),
                keys.TERMINATED: terminated.unsqueeze(-1),
                keys.TRUNCATED: truncated.unsqueeze(-1),
                keys.DONE: (terminated | truncated).unsqueeze(-1),
            }
        )
        return out

    def _recover(self, blowup, reward, terms):
        """Reset blown-up envs and zero their reward so no NaN leaves the env."""
        self._blowups += blowup.sum()
        if self.sync_free:
            self._reset_where(blowup)
        else:
            self._reset_envs(blowup.nonzero()[:, 0])
        reward = torch.where(blowup, torch.zeros_like(reward), reward)
        terms = {k: torch.where(blowup, torch.zeros_like(v), v) for k, v in terms.items()}
        return self._kinematics(), reward, terms

    def _heading_error(self, yaw: torch.Tensor | None = None) -> torch.Tensor:
        """[N] drift of the trunk's yaw (``yaw``, default: the current one) from the heading
        the yaw-rate command integrates to, wrapped to (-pi, pi]."""
        yaw = yaw_of(self.sim.qpos[:, 3:7]) if yaw is None else yaw
        return wrap_angle(yaw - self._heading_target)

    def _observe(
        self, kin: dict[str, torch.Tensor], blowup: torch.Tensor, terms: dict[str, torch.Tensor]
    ) -> TensorDict:
        s = self.cfg.obs_scales
        measured = self._noise.apply(kin, self._rng)
        joint_desc, body_desc = (d.clone() for d in self.description())  # callers may edit obs
        drift = self._heading_error() if self.cfg.privileged_heading else None
        return TensorDict(
            {
                keys.EMBODIMENT: {
                    keys.JOINT_DESCRIPTION[1]: joint_desc,
                    keys.BODY_DESCRIPTION[1]: body_desc,
                },
                keys.JOINT_STATE: obs.joint_state(
                    measured, self.body.nominal, self._prev_action, s
                ),
                keys.BODY_STATE: obs.body_state(measured, self.command, self._command_scale, s),
                keys.PRIVILEGED: obs.privileged(kin, self._foot_contact, s, drift),
                keys.COMMAND: self.command.clone(),
                keys.FOOT_CONTACT: self._foot_contact.clone(),
                keys.STEP_COUNT: self._step_count.unsqueeze(-1).clone(),
                keys.BLOWUP: blowup,
                keys.REWARD_TERMS: terms,
            },
            batch_size=self.batch_size,
            device=self.device,
        )


__all__ = ["Go2Env"]
