"""Exact resume of a ``Go2Env``: ``state_dict()`` holds everything its future depends on.

That is the simulator's full physics state per env (``SimBackend.state_dict``), the
embodiment of every env, the command, previous action, step counter, air time, foot contact,
start pose, penalty scale, blow-up count and the generator state: tensors and plain values
only, so ``torch.load(weights_only=True)`` reads it. Restored into an env built with the same
config and number of envs, the next steps are bit-identical to the uninterrupted run's.
"""

from __future__ import annotations

from typing import Any

import torch

from embodyrl.envs.body import FIELDS, check_field
from embodyrl.envs.kinematics import yaw_of

#: Per-env tensors of the env, by state_dict name -> attribute.
_TENSORS = {
    "command": "command",
    "prev_action": "_prev_action",
    "step_count": "_step_count",
    "air_time": "_air_time",
    "foot_contact": "_foot_contact",
    "start_pose": "_init_rpy",
    "penalty_scale": "_penalty_scale",
    "heading_target": "_heading_target",
}
#: Entries a state saved before they existed may lack -> how the loader derives them instead
#: (called after the physics state is restored).
_ADDED_LATER = {
    "heading_target": lambda env: yaw_of(env.sim.qpos[:, 3:7]).clone(),  # hold today's heading
}


class EnvStateMixin:
    """``state_dict`` / ``load_state_dict`` for :class:`~embodyrl.envs.Go2Env`."""

    def state_dict(self, *args, **kwargs) -> dict[str, Any]:
        """Everything the env's future depends on (see the module docstring)."""
        return {
            "num_envs": self.num_envs,
            "sim": self.sim.state_dict(),
            "body": {name: getattr(self.body, name).clone() for name in FIELDS},
            **{name: getattr(self, attr).clone() for name, attr in _TENSORS.items()},
            "blowup_count": int(self.blowup_count),
            "rng": self._rng.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any], *args, **kwargs) -> None:
        """Restore a :meth:`state_dict` of an env with the same config and ``num_envs``."""
        if int(state["num_envs"]) != self.num_envs:
            raise ValueError(
                f"env state is for {state['num_envs']} envs, this env has {self.num_envs}"
            )
        missing = sorted(set(FIELDS) - set(state["body"]))
        if missing:
            raise ValueError(f"env state lacks embodiment fields {missing}")
        for name in FIELDS:
            check_field(name, state["body"][name])
        missing = sorted(set(_TENSORS) - set(state) - set(_ADDED_LATER))
        if missing:
            raise ValueError(f"env state lacks {missing}")
        for name, attr in _TENSORS.items():
            if name not in state:
                continue
            value = torch.as_tensor(state[name])
            if value.shape != getattr(self, attr).shape:
                raise ValueError(
                    f"env state {name!r} has shape {tuple(value.shape)}, "
                    f"expected {tuple(getattr(self, attr).shape)}"
                )
        for name in FIELDS:
            getattr(self.body, name).copy_(state["body"][name])
        self._write_embodiment(self.env_ids(), FIELDS)
        self.sim.load_state_dict(state["sim"])
        for name, attr in _TENSORS.items():
            value = state[name] if name in state else _ADDED_LATER[name](self)
            setattr(self, attr, torch.as_tensor(value).to(self.device, copy=True))
        self.blowup_count = int(state["blowup_count"])
        self._rng.set_state(torch.as_tensor(state["rng"], dtype=torch.uint8))
