"""Watch a policy: one captioned episode of one condition, as a GIF or in MuJoCo's viewer.

:func:`play_episode` runs the deterministic policy (the base policy fed a description, or
the adaptive policy) on trial 0 of a condition and returns the poses and, per step, the
caption: the condition, the command, what the policy is told (description or adapter) and,
when an explicit adapter runs, its estimate of the changed legs' joint ranges and of the
trunk mass beside the truth. :func:`captioned_frames` draws those captions onto rendered
frames; :func:`view_poses` replays the poses in MuJoCo's interactive viewer.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch
from tensordict.nn import TensorDictModuleBase

from embodyrl.embodiment.terms import fixed_tensor
from embodyrl.eval.adaptive_env import (
    JOINT_INDEX,
    make_adaptive_env,
    physical_columns,
    trunk_mass_kg,
)
from embodyrl.eval.descriptions import (
    IMPLICIT,
    LABELS,
    TRUE,
    description_name,
    policy_descriptions,
    probe_policy,
)
from embodyrl.eval.rollout import base_go2, run_trials
from embodyrl.eval.video import episode_poses, playback_fps, render_poses
from embodyrl.keys import BODY_DESCRIPTION, EST_BODY_DESCRIPTION, EST_JOINT_PARAMS
from embodyrl.modules.loading import load_policy
from embodyrl.robots.go2 import constants as go2
from embodyrl.tasks.condition_env import make_condition_env
from embodyrl.tasks.conditions import Condition, parse_condition, resolve_conditions
from embodyrl.zoo import MODELS, resolve

#: Rows of the caption strip drawn above each frame.
CAPTION_ROWS = 4


@dataclass
class Episode:
    """One played episode of env 0: poses [T, nq], one caption (lines) per step, the model."""

    poses: np.ndarray
    captions: list[list[str]]
    model: mujoco.MjModel
    dt: float


def _command_text(condition: Condition) -> str:
    c = condition.command
    if c is None:
        return "random commands"
    return f"vx {c.vx:+.1f} m/s, vy {c.vy:+.1f} m/s, yaw {c.yaw_rate:+.1f} rad/s"


def changed_legs(condition: Condition) -> list[str]:
    """The legs whose joint-limit scale the condition sets below 1."""
    scales = condition.embodiment.get("joint_limit_scale")
    if scales is None:
        return []
    values = fixed_tensor("joint_limit_scale", scales)[0]
    return [leg for leg, f in zip(go2.LEG_NAMES, values.tolist(), strict=True) if f < 1.0]


def _estimate_lines(step, truth_step, columns, legs) -> list[str]:
    """Estimated against true joint range (the changed legs' calf) and trunk mass."""
    lines = []
    if columns and "range_min" in columns and "range_max" in columns:
        est = physical_columns(step.get(EST_JOINT_PARAMS), columns)
        for leg in legs[:1] or ["FR"]:
            j = JOINT_INDEX[f"{leg}_calf"]
            lines.append(
                f"{leg} calf range est [{est['range_min'][j]:+.2f}, {est['range_max'][j]:+.2f}]"
                f" rad, true [{truth_step['range_min'][j]:+.2f}, {truth_step['range_max'][j]:+.2f}]"
            )
    mass = trunk_mass_kg(step.get(EST_BODY_DESCRIPTION)).item()
    lines.append(f"trunk mass est {mass:.1f} kg, true {truth_step['trunk_mass']:.1f} kg")
    return lines


@torch.no_grad()
def play_episode(
    env,
    policy: TensorDictModuleBase,
    condition: Condition,
    told: str,
    num_steps: int,
    *,
    columns: tuple[str, ...] | None = None,
    truth: dict[str, torch.Tensor] | None = None,
) -> Episode:
    """Run ``policy`` (deterministic) on env 0 of ``env`` for ``num_steps`` control steps.

    ``told`` names what the policy is fed (e.g. ``"description: true (Oracle)"`` or
    ``"adapter: adapter_explicit"``). With an adapter, ``truth`` (see
    :attr:`~embodyrl.eval.adaptive_env.AdaptiveSetup.truth`) and ``columns`` (``()`` for a
    latent adapter) add its estimate against the truth to every caption.
    """
    adaptive = truth is not None
    keep = (EST_BODY_DESCRIPTION, BODY_DESCRIPTION) if adaptive else ()
    if adaptive and columns:
        keep = (*keep, EST_JOINT_PARAMS)
    traj = run_trials(env, policy, num_steps, keep=keep)
    go2_env = base_go2(env)
    model, _ = go2_env.render_state(0)
    head = [f"{condition.name}: {_command_text(condition)}", told]
    legs = changed_legs(condition)
    captions = []
    for t in range(num_steps):
        lines = [*head]
        if adaptive:
            truth_t = {k: v[0] for k, v in truth.items()}
            lines += _estimate_lines(traj[0]["steps"][t], truth_t, columns or (), legs)
        lines.append(f"t = {t * go2_env.dt:.2f} s")
        captions.append(lines)
    return Episode(episode_poses(traj, 0), captions, model, float(go2_env.dt))


def captioned_frames(frames: np.ndarray, captions: list[list[str]]) -> np.ndarray:
    """``frames`` [T, H, W, 3] with a black caption strip above each one: [T, H + s, W, 3]."""
    from PIL import Image, ImageDraw, ImageFont

    if len(frames) != len(captions):
        raise ValueError(f"{len(frames)} frames but {len(captions)} captions")
    font = ImageFont.load_default()
    rows = max(CAPTION_ROWS, max(len(c) for c in captions))
    strip = 12 * rows + 4
    out = []
    for frame, lines in zip(frames, captions, strict=True):
        img = Image.new("RGB", (frame.shape[1], frame.shape[0] + strip))
        img.paste(Image.fromarray(frame), (0, strip))
        draw = ImageDraw.Draw(img)
        for i, line in enumerate(lines):
            draw.text((4, 2 + 12 * i), line, fill=(255, 255, 255), font=font)
        out.append(np.asarray(img))
    return np.stack(out)


def view_poses(episode: Episode) -> None:  # pragma: no cover - needs a display
    """Replay ``episode`` in real time in MuJoCo's interactive viewer (needs a display)."""
    import mujoco.viewer

    data = mujoco.MjData(episode.model)
    with mujoco.viewer.launch_passive(episode.model, data) as viewer:
        for qpos in episode.poses:
            if not viewer.is_running():
                break
            data.qpos[:] = qpos
            mujoco.mj_forward(episode.model, data)
            viewer.sync()
            time.sleep(episode.dt)


@dataclass
class PlaySettings:
    """A checked ``configs/play.yaml``."""

    policy: Path
    adapter: Path | None
    condition: Condition
    description: str
    steps: int
    every: int
    width: int
    height: int
    seed: int
    viewer: bool
    out: Path


def _positive_int(cfg: Mapping[str, Any], key: str, high: int) -> int:
    value = cfg.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
        raise ValueError(f"{key}={value!r}: need an integer in [1, {high}]")
    return value


def _checkpoint(cfg: Mapping[str, Any], key: str) -> Path | None:
    value = cfg.get(key)
    if value is None and key == "adapter":
        return None
    if isinstance(value, str | os.PathLike):
        path = resolve(value, kind="adapter" if key == "adapter" else "policy", key=key)
        if path.is_file():
            return path
    raise FileNotFoundError(
        f"{key}={value!r}: no such checkpoint file or shipped model (the zoo has {sorted(MODELS)})"
    )


def check_play_config(cfg: Mapping[str, Any]) -> PlaySettings:
    """Every value of a play config checked before any work; errors name key, value and what
    is allowed."""
    known = {f for f in PlaySettings.__dataclass_fields__}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise ValueError(f"unknown play settings {unknown}; known: {sorted(known)}")
    spec = cfg.get("condition")
    condition = (
        parse_condition(spec) if isinstance(spec, Mapping) else resolve_conditions([spec])[0]
    )
    viewer = cfg.get("viewer", False)
    if not isinstance(viewer, bool):
        raise ValueError(f"viewer={viewer!r}: need true or false")
    if viewer and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise RuntimeError("viewer=true needs a display (DISPLAY is unset); leave viewer=false")
    seed = cfg.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed={seed!r}: need an integer")
    policy, adapter = _checkpoint(cfg, "policy"), _checkpoint(cfg, "adapter")
    description = description_name(cfg.get("description", True))
    who = adapter.parent.name if adapter is not None else f"{policy.parent.name}_{description}"
    out = Path(cfg.get("out") or Path("runs") / "play" / f"{condition.name}_{who}.gif")
    if not viewer:
        if out.suffix.lower() != ".gif":
            raise ValueError(f"out={str(out)!r}: need a .gif path")
        out.parent.mkdir(parents=True, exist_ok=True)
        if not os.access(out.parent, os.W_OK):
            raise PermissionError(f"out={str(out)!r}: folder {out.parent} is not writable")
    return PlaySettings(
        policy,
        adapter,
        condition,
        description,
        _positive_int(cfg, "steps", 50_000),
        _positive_int(cfg, "every", 1000),
        _positive_int(cfg, "width", 1920),
        _positive_int(cfg, "height", 1080),
        seed,
        viewer,
        out,
    )


def play(settings: PlaySettings) -> tuple[Episode, np.ndarray | None, int]:
    """(the episode, its captioned frames or ``None`` when shown in the viewer, GIF fps)."""
    if settings.adapter is not None:
        setup = make_adaptive_env(
            settings.policy, settings.adapter, settings.condition, num_envs=1, seed=settings.seed
        )
        env, actor, told = setup.env, setup.actor, f"adapter: {settings.adapter.parent.name}"
        extra = {"columns": setup.columns, "truth": setup.truth}
    else:
        actor, state = load_policy(settings.policy)
        env_cfg = state.get("config", {}).get("env")
        # an implicit policy reads no description: the default (true) becomes its one row
        asked = settings.description
        (description,) = policy_descriptions(actor, [asked], given=asked != TRUE)
        env = make_condition_env(settings.condition, 1, settings.seed, env_cfg)
        actor = probe_policy(actor, description, env_cfg)
        label = LABELS.get(description, description)
        told = (
            "its history window (implicit: no description)"
            if description == IMPLICIT
            else f"description: {description} ({label})"
        )
        extra = {}
    episode = play_episode(env, actor, settings.condition, told, settings.steps, **extra)
    fps = playback_fps(env, settings.every)
    env.close()
    if settings.viewer:
        view_poses(episode)
        return episode, None, fps
    poses = episode.poses[:: settings.every]
    frames = render_poses(episode.model, poses, settings.width, settings.height)
    return episode, captioned_frames(frames, episode.captions[:: settings.every]), fps


__all__ = [
    "CAPTION_ROWS",
    "Episode",
    "PlaySettings",
    "captioned_frames",
    "changed_legs",
    "check_play_config",
    "play",
    "play_episode",
    "view_poses",
]
