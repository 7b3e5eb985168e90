"""Render an evaluation episode of one env to frames (headless), for GIFs and W&B.

The episode runs through the same rollout as the metrics
(:func:`~embodyrl.eval.rollout.run_trials`); the frames are drawn afterwards from the probed
truth (trunk pose and joint angles), so videos show exactly the trials that were measured.

MuJoCo picks its OpenGL backend when it is first imported. ``import embodyrl`` chooses EGL
(then OSMesa) when there is no display and ``MUJOCO_GL`` is unset (embodyrl/gl.py).
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase

from embodyrl.eval.rollout import PROBE, base_go2, run_trials
from embodyrl.gl import before_first_context
from embodyrl.keys import NEXT


def playback_fps(env: EnvBase, every: int) -> int:
    """Frames per second that play ``record_episode(env, ..., every=every)`` in real time."""
    return max(1, round(1.0 / (every * base_go2(env).dt)))


def _camera(model: mujoco.MjModel, distance: float) -> mujoco.MjvCamera:
    """A camera that follows the trunk from the front-left, slightly above."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    cam.distance, cam.azimuth, cam.elevation = distance, 135.0, -20.0
    return cam


def episode_poses(traj, env_index: int = 0) -> np.ndarray:
    """qpos [T, nq] of env ``env_index`` in a :func:`run_trials` result: the state before each
    step."""
    traj = traj[env_index]
    parts = ("base_pos", "base_quat", "joint_pos")
    start = torch.cat([traj["start", k] for k in parts], -1).unsqueeze(0)
    after = torch.cat([traj["steps", NEXT, PROBE, k] for k in parts], -1)
    return torch.cat([start, after[:-1]]).double().numpy()


def render_poses(
    model: mujoco.MjModel,
    poses: np.ndarray,
    width: int = 320,
    height: int = 240,
    distance: float = 1.4,
) -> np.ndarray:
    """Draw each qpos of ``poses`` [T, nq] with ``model``: uint8 ``[T, height, width, 3]``.
    Raises ``RuntimeError`` when no OpenGL context can be made."""
    before_first_context()  # triton before EGL loads Mesa's LLVM (embodyrl/gl.py)
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as e:  # no display / no EGL / no OSMesa
        raise RuntimeError(
            "could not create an OpenGL context for rendering; on a headless machine set "
            f"MUJOCO_GL=egl or MUJOCO_GL=osmesa before importing mujoco ({e})"
        ) from e
    data, camera, frames = mujoco.MjData(model), _camera(model, distance), []
    try:
        for qpos in poses:
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.stack(frames)


@torch.no_grad()
def record_episode(
    env: EnvBase,
    policy: TensorDictModuleBase,
    num_steps: int = 250,
    env_index: int = 0,
    every: int = 2,
    width: int = 320,
    height: int = 240,
    distance: float = 1.4,
) -> np.ndarray:
    """Run ``policy`` deterministically on ``env`` from a reset for ``num_steps`` control
    steps and render env ``env_index`` every ``every`` steps: uint8 ``[T, height, width, 3]``.

    Rendering uses env ``env_index``'s own model, so its embodiment (payload, joint ranges) is
    the one simulated. Raises ``RuntimeError`` when no OpenGL context can be made.
    """
    if num_steps < 1 or every < 1:
        raise ValueError(f"num_steps={num_steps} and every={every} must be >= 1")
    go2 = base_go2(env)
    if not 0 <= env_index < go2.num_envs:
        raise IndexError(f"env_index {env_index} is out of range for {go2.num_envs} envs")
    model, _ = go2.render_state(env_index)
    poses = episode_poses(run_trials(env, policy, num_steps), env_index)[::every]
    return render_poses(model, poses, width, height, distance)


__all__ = ["episode_poses", "playback_fps", "record_episode", "render_poses"]
