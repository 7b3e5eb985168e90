"""A scripted stand-in for ``Go2Env``: robots whose motion, falls and joint speeds are known
exactly, so the evaluation's numbers can be checked against hand-computed answers.

Each env moves at a fixed body-frame velocity and yaw rate from a start heading, reports a
constant joint speed with optional spikes, and terminates at a chosen step. It offers what the
evaluation reads of a Go2Env: ``physics_state()``, ``dt`` and ``cfg`` (episode length,
rewards).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from embodyrl.envs.config import RewardConfig

NEVER = 10**9


class ScriptedRobot(EnvBase):
    """N scripted robots; every argument is a list with one entry per env."""

    batch_locked = True

    def __init__(
        self,
        command,
        velocity,
        yaw_rate,
        start_yaw=None,
        fall_step=None,
        spike_step=None,
        joint_speed=1.0,
        spike_speed=20.0,
        episode_length=50,
        dt=0.02,
    ):
        n = len(command)
        super().__init__(batch_size=torch.Size([n]))
        self.num_envs, self.dt = n, dt
        self.cfg = SimpleNamespace(episode_length=episode_length, rewards=RewardConfig())
        self.cmd = torch.tensor(command, dtype=torch.float32)
        self.vel = torch.tensor(velocity, dtype=torch.float32)
        self.omega = torch.tensor(yaw_rate, dtype=torch.float32)
        self.yaw0 = torch.tensor(start_yaw or [0.0] * n, dtype=torch.float32)
        self.fall = torch.tensor([NEVER if s is None else s for s in fall_step or [None] * n])
        self.spike = torch.tensor([NEVER if s is None else s for s in spike_step or [None] * n])
        self.joint_speed, self.spike_speed = joint_speed, spike_speed
        self.pos = torch.zeros(n, 3)
        self.yaw = self.yaw0.clone()
        self.steps = torch.zeros(n, dtype=torch.long)
        flag = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool)  # noqa: E731
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, 1)),
            command=Unbounded(shape=(n, 3)),
            blowup=flag(),
            shape=(n,),
        )
        self.action_spec = Unbounded(shape=(n, 12))
        self.reward_spec = Unbounded(shape=(n, 1))
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,))

    def _set_seed(self, seed):
        pass

    def physics_state(self) -> TensorDict:
        n = self.num_envs
        half = self.yaw / 2
        quat = torch.stack([half.cos(), torch.zeros(n), torch.zeros(n), half.sin()], -1)
        qdot = torch.full((n, 12), self.joint_speed)
        qdot[self.steps == self.spike, 0] = self.spike_speed
        zeros = torch.zeros(n, 3)
        return TensorDict(
            {
                "base_pos": self.pos.clone(),
                "base_quat": quat,
                "base_lin_vel": zeros,
                "base_lin_vel_body": torch.cat([self.vel, torch.zeros(n, 1)], -1),
                "base_ang_vel": torch.stack([torch.zeros(n), torch.zeros(n), self.omega], -1),
                "joint_pos": torch.zeros(n, 12),
                "joint_vel": qdot,
                "joint_torque": torch.zeros(n, 12),
                "height": torch.full((n, 1), 0.3),
            },
            batch_size=[n],
        )

    def _obs(self, **extra) -> TensorDict:
        n = self.num_envs
        false = torch.zeros(n, 1, dtype=torch.bool)
        out = {"observation": torch.zeros(n, 1), "command": self.cmd.clone(), "blowup": false}
        out.update(done=false.clone(), terminated=false.clone(), truncated=false.clone())
        out.update(extra)
        return TensorDict(out, batch_size=[n])

    def _reset(self, tensordict=None, **kwargs):
        mask = None if tensordict is None else tensordict.get("_reset", None)
        ids = torch.ones(self.num_envs, dtype=torch.bool) if mask is None else mask.reshape(-1)
        self.pos[ids] = 0.0
        self.yaw[ids] = self.yaw0[ids]
        self.steps[ids] = 0
        return self._obs()

    def _step(self, tensordict):
        mid = self.yaw + 0.5 * self.omega * self.dt
        c, s = mid.cos(), mid.sin()
        vx, vy = self.vel.unbind(-1)
        self.pos[:, 0] += (c * vx - s * vy) * self.dt
        self.pos[:, 1] += (s * vx + c * vy) * self.dt
        self.yaw = self.yaw + self.omega * self.dt
        self.steps += 1
        terminated = (self.steps == self.fall).unsqueeze(-1)
        truncated = (self.steps >= self.cfg.episode_length).unsqueeze(-1)
        return self._obs(
            reward=torch.ones(self.num_envs, 1),
            terminated=terminated,
            truncated=truncated,
            done=terminated | truncated,
        )


def still_policy() -> TensorDictModule:
    """Zero actions (the scripted robots ignore them)."""
    return TensorDictModule(
        lambda obs: torch.zeros(*obs.shape[:-1], 12), in_keys=["observation"], out_keys=["action"]
    )


FULL_CIRCLE = 2 * math.pi
