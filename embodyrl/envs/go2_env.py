"""``Go2Env``: batched Unitree Go2 velocity tracking as a TorchRL ``EnvBase``.

Every env carries its own embodiment (:class:`~embodyrl.embodiment.params.Embodiment`),
written into its own simulator model; the observation reports it as the normalised
description the URMA policy conditions on (keys in ``docs/interfaces.md``).
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Iterable

import mujoco
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from embodyrl.embodiment.description import (
    BODY_DESC_DIM,
    JOINT_DESC_DIM,
    describe,
    joint_structure,
)
from embodyrl.embodiment.params import Embodiment
from embodyrl.envs.commands import CommandSampler
from embodyrl.envs.config import Go2EnvConfig
from embodyrl.envs.kinematics import from_roll_pitch_yaw, rotate_inverse
from embodyrl.envs.noise import SensorNoise
from embodyrl.envs.rewards import StepState, check_reward_config, compute_rewards
from embodyrl.robots.go2 import build_model
from embodyrl.robots.go2 import constants as go2
from embodyrl.sim import MujocoCpuBackend, SimBackend

_EMBODIMENT_FIELDS = tuple(f.name for f in dataclasses.fields(Embodiment))
_PRIVILEGED_DIM = 8
_GRAVITY_DIR = torch.tensor([0.0, 0.0, -1.0])


def _sensor_columns(model: mujoco.MjModel, names: Iterable[str]) -> torch.Tensor:
    """First sensordata column of each named sensor."""
    return torch.tensor([int(model.sensor(n).adr[0]) for n in names], dtype=torch.long)


class Go2Env(EnvBase):
    """N Unitree Go2 robots tracking velocity commands at 50 Hz.

    Args:
        num_envs: batch size N.
        seed: seed of the env's generator (commands, resets); ``None`` draws one.
        cfg: task configuration (defaults: :class:`Go2EnvConfig`).
        backend: a ready simulator backend; by default a :class:`MujocoCpuBackend` over
            per-env copies of :func:`embodyrl.robots.go2.build_model`.
        nthread: worker threads of the default backend (default: all cores).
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
        device: str | torch.device = "cpu",
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        num_envs = int(num_envs)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        self.cfg = cfg = cfg or Go2EnvConfig()
        check_reward_config(cfg.rewards)
        if cfg.episode_length < 1:
            raise ValueError(f"episode_length must be >= 1, got {cfg.episode_length}")
        self.num_envs = num_envs
        model = build_model()
        self.sim = backend or MujocoCpuBackend(model, num_envs, cfg.n_substeps, nthread=nthread)
        self.dt = float(model.opt.timestep) * cfg.n_substeps
        self.commands = CommandSampler(cfg.commands)
        self._structure = joint_structure(model)
        self._torque_cols = _sensor_columns(model, (f"{j}_torque" for j in go2.JOINT_NAMES))
        self._foot_cols = _sensor_columns(model, (f"{leg}_foot_contact" for leg in go2.LEG_NAMES))
        self._collision_cols = _sensor_columns(
            model,
            ["trunk_contact"]
            + [f"{leg}_{part}_contact" for leg in go2.LEG_NAMES for part in ("hip", "thigh")],
        )

        n, j, f = num_envs, go2.NUM_JOINTS, len(go2.LEG_NAMES)
        self.num_joints = j
        self.body = Embodiment.go2(n, friction=cfg.floor_friction)
        self.init_rpy = torch.zeros(n, 3)  # orientation at the next reset (roll, pitch, yaw)
        self.penalty_scale = torch.ones(n)  # curriculum factor on the negative reward terms
        self.command = torch.zeros(n, 3)
        self.prev_action = torch.zeros(n, j)
        self.step_count = torch.zeros(n, dtype=torch.long)
        self.air_time = torch.zeros(n, f)
        self.foot_contact = torch.zeros(n, f, dtype=torch.bool)
        self.blowup_count = 0
        self._description: tuple[torch.Tensor, torch.Tensor] | None = None
        self._command_scale = torch.tensor(cfg.obs_scales.command, dtype=torch.float32)
        self._rng = torch.Generator()
        self._noise = SensorNoise(cfg.sensor_noise, j)
        self._make_specs()
        self.set_seed(seed if seed is not None else int(torch.randint(0, 2**31 - 1, ()).item()))
        self._write_embodiment(torch.arange(n), _EMBODIMENT_FIELDS)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        n, j, f = self.num_envs, self.num_joints, len(go2.LEG_NAMES)
        vec = lambda *shape: Unbounded(shape=(n, *shape), dtype=torch.float32)  # noqa: E731
        terms = {k: vec(1) for k, v in self.cfg.rewards.scales.items() if v != 0.0}
        self.observation_spec = Composite(
            embodiment=Composite(
                joint_description=vec(j, JOINT_DESC_DIM),
                body_description=vec(BODY_DESC_DIM),
                shape=(n,),
            ),
            joint_state=vec(j, 3),
            body_state=vec(9),
            privileged=vec(_PRIVILEGED_DIM),
            command=vec(3),
            foot_contact=Categorical(2, shape=(n, f), dtype=torch.bool),
            step_count=Unbounded(shape=(n, 1), dtype=torch.long),
            blowup=Categorical(2, shape=(n, 1), dtype=torch.bool),
            reward_terms=Composite(terms, shape=(n,)),
            shape=(n,),
        )
        clip = self.cfg.action_clip
        self.action_spec = Bounded(-clip, clip, shape=(n, j), dtype=torch.float32)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32)
        flag = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool)  # noqa: E731
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,))

    def _set_seed(self, seed: int | None) -> None:
        self._rng.manual_seed(int(seed) if seed is not None else 0)

    # ------------------------------------------------------------- embodiment
    def _ids(self, env_ids: torch.Tensor | Iterable[int] | None) -> torch.Tensor:
        if env_ids is None:
            return torch.arange(self.num_envs)
        ids = torch.as_tensor(env_ids, dtype=torch.long).reshape(-1)
        if ids.numel() and (ids.min() < 0 or ids.max() >= self.num_envs):
            raise IndexError(f"env ids must lie in [0, {self.num_envs}), got {ids.tolist()}")
        return ids

    def set_embodiment(
        self, env_ids: torch.Tensor | Iterable[int] | None = None, **values: torch.Tensor
    ) -> None:
        """Change embodiment fields of ``env_ids`` (all envs when None), in physics and in the
        observed description, e.g. ``env.set_embodiment([3], trunk_mass=11.9)``.

        Fields are those of :class:`Embodiment`; values broadcast to ``[k, ...]``.
        """
        unknown = sorted(set(values) - set(_EMBODIMENT_FIELDS))
        if unknown:
            raise ValueError(f"unknown embodiment fields {unknown}; known: {_EMBODIMENT_FIELDS}")
        ids = self._ids(env_ids)
        new: dict[str, torch.Tensor] = {}
        for name, value in values.items():  # validate everything before changing anything
            target = getattr(self.body, name)[ids]
            new[name] = torch.as_tensor(value, dtype=torch.float32).expand_as(target).clone()
            _validate_field(name, new[name])
        for name, value in new.items():
            getattr(self.body, name)[ids] = value
        self._write_embodiment(ids, values)

    def _write_embodiment(self, ids: torch.Tensor, names: Iterable[str]) -> None:
        names, b = set(names), self.body
        if "trunk_mass" in names:
            self.sim.set_trunk_mass(ids, b.trunk_mass[ids])
        if "joint_range" in names:
            self.sim.set_joint_ranges(ids, b.joint_range[ids])
        if "torque_limit" in names:
            self.sim.set_torque_limits(ids, b.torque_limit[ids])
        if names & {"kp", "kd"}:
            self.sim.set_pd_gains(ids, b.kp[ids], b.kd[ids])
        if "friction" in names:
            self.sim.set_floor_friction(ids, b.friction[ids])
        if "gravity" in names:
            self.sim.set_gravity(ids, b.gravity[ids])
        self._description = None

    def push(self, env_ids: torch.Tensor | Iterable[int], delta_v: torch.Tensor) -> None:
        """Kick the trunk of ``env_ids`` by a world-frame velocity ``delta_v`` [k, 3] (m/s)."""
        ids = self._ids(env_ids)
        self.sim.push(ids, torch.as_tensor(delta_v, dtype=torch.float32).expand(len(ids), 3))

    def description(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Current (joint description [N, J, 13], body description [N, 1])."""
        if self._description is None:
            self._description = describe(self.body, self._structure)
        return self._description

    # ------------------------------------------------------------------ reset
    def _reset_envs(self, ids: torch.Tensor) -> None:
        k = len(ids)
        if k == 0:
            return
        qpos = torch.zeros(k, self.sim.nq)
        qpos[:, 2] = go2.STANDING_HEIGHT + self.cfg.init_height_clearance
        qpos[:, 3:7] = from_roll_pitch_yaw(self.init_rpy[ids])
        qpos[:, 7:] = self.body.nominal[ids]
        self.sim.set_state(ids, qpos, torch.zeros(k, self.sim.nv))
        self.command[ids] = self.commands.sample(k, self._rng)
        self.prev_action[ids] = 0.0
        self.step_count[ids] = 0
        self.air_time[ids] = 0.0
        self.foot_contact[ids] = False

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        ids = torch.arange(self.num_envs) if mask is None else mask.reshape(-1).nonzero()[:, 0]
        self._reset_envs(ids)
        zeros = torch.zeros(self.num_envs, 1, dtype=torch.bool)
        terms = {k: torch.zeros(self.num_envs, 1) for k in self.observation_spec["reward_terms"]}
        out = self._observe(self._kinematics(), zeros, terms)
        out.update({"done": zeros, "terminated": zeros.clone(), "truncated": zeros.clone()})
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
            "projected_gravity": rotate_inverse(quat, _GRAVITY_DIR.expand(self.num_envs, 3)),
        }

    def physics_state(self) -> TensorDict:
        """Noise-free truth of every env now, in physical units (batch [N]).

        ``base_pos`` [N, 3] world (m), ``base_quat`` [N, 4] (w, x, y, z), ``base_lin_vel``
        [N, 3] world (m/s), ``base_lin_vel_body`` [N, 3], ``base_ang_vel`` [N, 3] body frame
        (rad/s), ``joint_pos``/``joint_vel`` [N, J] (rad, rad/s), ``joint_torque`` [N, J]
        (N m, the last substep's actuator force; 0 right after a reset), ``height`` [N, 1] (m).
        After an auto-reset the values are the new episode's.
        """
        qpos, qvel = self.sim.qpos, self.sim.qvel
        quat = qpos[:, 3:7]
        return TensorDict(
            {
                "base_pos": qpos[:, :3],
                "base_quat": quat,
                "base_lin_vel": qvel[:, :3],
                "base_lin_vel_body": rotate_inverse(quat, qvel[:, :3]),
                "base_ang_vel": qvel[:, 3:6],
                "joint_pos": qpos[:, 7:],
                "joint_vel": qvel[:, 6:],
                "joint_torque": self.sim.sensordata[:, -1, self._torque_cols],
                "height": qpos[:, 2:3],
            },
            batch_size=self.batch_size,
        )

    def _check_action(self, action: torch.Tensor) -> None:
        expected = (self.num_envs, self.num_joints)
        if tuple(action.shape) != expected:
            raise ValueError(f"action has shape {tuple(action.shape)}, expected {expected}")
        finite = torch.isfinite(action).all(-1)
        if not bool(finite.all()):
            bad = (~finite).nonzero()[:, 0].tolist()
            raise ValueError(f"action contains NaN or inf in envs {bad[:10]}")

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        self._check_action(action)
        clip = self.cfg.action_clip
        action = action.to(torch.float32).clamp(-clip, clip)
        self.sim.step(self.body.nominal + self.cfg.action_scale * action)

        kin = self._kinematics()
        sensors = self.sim.sensordata
        contact = (sensors[:, :, self._foot_cols] > 0).any(1)
        first_contact = contact & ~self.foot_contact
        self.air_time += self.dt
        state = StepState(
            **kin,
            command=self.command,
            torque=sensors[:, -1, self._torque_cols],
            nominal=self.body.nominal,
            joint_range=self.body.joint_range,
            torque_limit=self.body.torque_limit,
            velocity_limit=self.body.velocity_limit,
            action=action,
            prev_action=self.prev_action,
            first_contact=first_contact,
            air_time=self.air_time,
        )
        reward, terms = compute_rewards(state, self.cfg.rewards, self.dt, self.penalty_scale)
        self.air_time = self.air_time * ~contact
        self.foot_contact = contact
        self.prev_action = action
        self.step_count += 1

        collided = (sensors[:, :, self._collision_cols] > 0).any(2).any(1)
        fell = (-kin["projected_gravity"][:, 2] < self.cfg.fall_tilt_cos) | (
            kin["height"] < self.cfg.fall_height
        )
        terminated = collided | fell
        if self.cfg.terminate_above_joint_speed is not None:
            terminated |= kin["qdot"].abs().amax(-1) > self.cfg.terminate_above_joint_speed
        truncated = self.step_count >= self.cfg.episode_length
        resample = self.commands.resample_mask(self.num_envs, self._rng)
        if bool(resample.any()):
            self.command[resample] = self.commands.sample(int(resample.sum()), self._rng)

        blowup = self.sim.unstable()
        if bool(blowup.any()):
            kin, reward, terms = self._recover(blowup, reward, terms)
            terminated, truncated = terminated & ~blowup, truncated | blowup

        out = self._observe(
            kin, blowup.unsqueeze(-1), {k: v.unsqueeze(-1) for k, v in terms.items()}
        )
        out.update(
            {
                "reward": reward.unsqueeze(-1),
                "terminated": terminated.unsqueeze(-1),
                "truncated": truncated.unsqueeze(-1),
                "done": (terminated | truncated).unsqueeze(-1),
            }
        )
        return out

    def _recover(self, blowup, reward, terms):
        """Reset blown-up envs and zero their reward so no NaN leaves the env."""
        self.blowup_count += int(blowup.sum())
        self._reset_envs(blowup.nonzero()[:, 0])
        reward = torch.where(blowup, torch.zeros_like(reward), reward)
        terms = {k: torch.where(blowup, torch.zeros_like(v), v) for k, v in terms.items()}
        return self._kinematics(), reward, terms

    def _observe(
        self, kin: dict[str, torch.Tensor], blowup: torch.Tensor, terms: dict[str, torch.Tensor]
    ) -> TensorDict:
        s = self.cfg.obs_scales
        kin = self._noise.apply(kin, self._rng)
        joint_desc, body_desc = (d.clone() for d in self.description())  # callers may edit obs
        joint_state = torch.stack(
            [
                (kin["q"] - self.body.nominal) * s.joint_pos,
                kin["qdot"] * s.joint_vel,
                self.prev_action,
            ],
            dim=-1,
        )
        body_state = torch.cat(
            [
                kin["ang_vel"] * s.ang_vel,
                self.command * self._command_scale,
                kin["projected_gravity"],
            ],
            dim=-1,
        )
        privileged = torch.cat(
            [
                kin["lin_vel"] * s.lin_vel,
                kin["height"].unsqueeze(-1),
                self.foot_contact.to(torch.float32),
            ],
            dim=-1,
        )
        return TensorDict(
            {
                "embodiment": {"joint_description": joint_desc, "body_description": body_desc},
                "joint_state": joint_state,
                "body_state": body_state,
                "privileged": privileged,
                "command": self.command.clone(),
                "foot_contact": self.foot_contact.clone(),
                "step_count": self.step_count.unsqueeze(-1).clone(),
                "blowup": blowup,
                "reward_terms": terms,
            },
            batch_size=self.batch_size,
        )


def _validate_field(name: str, value: torch.Tensor) -> None:
    """Reject embodiment values that would make the physics meaningless."""
    positive = {"trunk_mass", "torque_limit", "velocity_limit"}
    non_negative = {"kp", "kd", "friction"}
    if not bool(torch.isfinite(value).all()):
        raise ValueError(f"embodiment field {name!r} has non-finite values")
    if name in positive and bool((value <= 0).any()):
        raise ValueError(f"embodiment field {name!r} must be > 0, got min {value.min().item()}")
    if name in non_negative and bool((value < 0).any()):
        raise ValueError(f"embodiment field {name!r} must be >= 0, got min {value.min().item()}")
    if name == "joint_range" and bool((value[..., 0] > value[..., 1]).any()):
        raise ValueError("embodiment field 'joint_range' has low > high for some joint")


__all__ = ["Go2Env"]
