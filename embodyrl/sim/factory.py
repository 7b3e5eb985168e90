"""Build a simulator backend by name (``Go2EnvConfig.backend``)."""

from __future__ import annotations

import mujoco
import torch

from embodyrl.sim.backend import SimBackend
from embodyrl.sim.mujoco_cpu import MujocoCpuBackend

#: Backend names a config may give, each with what it runs on.
BACKENDS = {
    "mujoco_cpu": "MuJoCo's C engine, one MjModel per env, on a CPU thread pool",
    "warp": "MuJoCo Warp, model fields batched per world, on a Warp device (cpu or cuda)",
}


def make_backend(
    name: str,
    model: mujoco.MjModel,
    num_envs: int,
    n_substeps: int,
    *,
    nthread: int | None = None,
    warp_device: str = "cpu",
    torch_device: str | torch.device = "cpu",
) -> SimBackend:
    """The backend called ``name`` (a key of :data:`BACKENDS`) over ``num_envs`` copies of
    ``model``; ``nthread`` is for ``mujoco_cpu``, ``warp_device`` for ``warp``, whose tensors
    live on ``torch_device`` (the env's)."""
    if name == "mujoco_cpu":
        return MujocoCpuBackend(model, num_envs, n_substeps, nthread=nthread)
    if name == "warp":
        try:
            from embodyrl.sim.mujoco_warp import MujocoWarpBackend
        except ImportError as err:
            raise ImportError(
                f"backend='warp' needs mujoco-warp and warp-lang ({err}); install the extra: "
                "pip install -e '.[warp]'"
            ) from err
        return MujocoWarpBackend(
            model, num_envs, n_substeps, device=warp_device, torch_device=torch_device
        )
    raise ValueError(f"backend={name!r} is unknown; allowed: {sorted(BACKENDS)}")


__all__ = ["BACKENDS", "make_backend"]
