"""Closed-loop rollouts for evaluation: TorchRL's collector plus a probe of the physical truth.

:class:`PhysicsProbe` writes the env's noise-free ``physics_state()`` under ``("eval", ...)``
after every reset and step, so metrics and videos read the truth, not the (noisy, scaled)
observations. :func:`run_trials` streams the episode through a TorchRL ``Collector`` in chunks
and keeps only the keys the metrics need (``TRAJECTORY_KEYS``), so a thousand envs for a
thousand steps fit in memory.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import Collector
from torchrl.data import Composite, Unbounded
from torchrl.envs import EnvBase, Transform, TransformedEnv
from torchrl.envs.utils import ExplorationType

from embodyrl.keys import BLOWUP, COMMAND, NEXT, REWARD, TERMINATED

PROBE = "eval"
"""Sub-key of the probe's truth; eval-only (the policy never reads it)."""

#: physics_state() entries the probe keeps, with their widths.
PROBED = {
    "base_pos": 3,
    "base_quat": 4,
    "base_lin_vel_body": 3,
    "base_ang_vel": 3,
    "joint_pos": 12,
    "joint_vel": 12,
}


def base_go2(env: EnvBase):
    """The ``Go2Env`` (or any env with ``physics_state()``) under any transforms."""
    while hasattr(env, "base_env"):
        env = env.base_env
    return env


class PhysicsProbe(Transform):
    """Copies ``physics_state()`` of the base env into ``("eval", name)`` (see :data:`PROBED`)."""

    def _probe(self, tensordict: TensorDictBase) -> TensorDictBase:
        state = base_go2(self.container).physics_state()
        for name in PROBED:
            tensordict.set((PROBE, name), state[name].to(torch.float32).clone())
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._probe(next_tensordict)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._probe(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        observation_spec[PROBE] = Composite(
            {k: Unbounded(shape=(*shape, w), dtype=torch.float32) for k, w in PROBED.items()},
            shape=shape,
        )
        return observation_spec


def probed(env: EnvBase) -> TransformedEnv:
    """``env`` with a :class:`PhysicsProbe` appended (once; a ``TransformedEnv`` gets it in
    place, so a cached env is probed only the first time)."""
    if isinstance(env, TransformedEnv) and any(isinstance(t, PhysicsProbe) for t in env.transform):
        return env
    if isinstance(env, TransformedEnv):
        env.append_transform(PhysicsProbe())
        return env
    return TransformedEnv(env, PhysicsProbe())


#: What :func:`run_trials` keeps of every collected step.
TRAJECTORY_KEYS = (
    COMMAND,
    (NEXT, REWARD),
    (NEXT, TERMINATED),
    (NEXT, BLOWUP),
    *((NEXT, PROBE, k) for k in PROBED),
)


@torch.no_grad()
def run_trials(
    env: EnvBase,
    policy: TensorDictModuleBase,
    num_steps: int,
    *,
    chunk: int = 50,
    exploration: ExplorationType = ExplorationType.DETERMINISTIC,
    keep: Sequence[NestedKey] = (),
) -> TensorDict:
    """Run ``policy`` on every env of ``env`` from a reset for ``num_steps`` control steps.

    Returns a TensorDict [N] with ``"steps"`` [N, num_steps] (the :data:`TRAJECTORY_KEYS` of
    every step, plus the ``keep`` keys) and ``"start"`` [N] (the truth right after the first
    reset). Envs that end
    their episode are auto-reset by the collector; callers read the first episode only.
    """
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}")
    env = probed(env)
    n = int(env.batch_size[0])
    per_batch = min(chunk, num_steps)
    collector = Collector(
        env,
        policy,
        frames_per_batch=n * per_batch,
        total_frames=n * -(-num_steps // per_batch) * per_batch,
        exploration_type=exploration,
        auto_register_policy_transforms=False,
    )
    parts, start = [], None
    try:
        for batch in collector:
            if start is None:  # the root of the first step is the state after the reset
                start = batch[:, 0].get(PROBE).clone()
            parts.append(batch.select(*TRAJECTORY_KEYS, *keep).clone())
    finally:
        collector.shutdown()
    steps = torch.cat(parts, dim=1)[:, :num_steps]
    return TensorDict({"steps": steps, "start": start}, batch_size=[n])


__all__ = ["PROBE", "PROBED", "PhysicsProbe", "TRAJECTORY_KEYS", "base_go2", "probed", "run_trials"]
