"""Headless OpenGL (embodyrl/gl.py): EGL, then OSMesa, chosen only without a display and a
user's MUJOCO_GL; no GLFW warning on import; and EGL must not crash triton where installed."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from embodyrl.gl import choose_headless_gl, headless_backend

ROOT = Path(__file__).resolve().parents[1]


def libraries(*names):
    return lambda lib: f"lib{lib}.so" if lib in names else None


@pytest.mark.parametrize(
    ("environ", "found", "backend"),
    [
        ({}, ("EGL", "OSMesa"), "egl"),
        ({}, ("OSMesa",), "osmesa"),
        ({}, (), None),  # neither: MuJoCo's default
        ({"DISPLAY": ":0"}, ("EGL", "OSMesa"), None),  # a display: GLFW
        ({"WAYLAND_DISPLAY": "wayland-0"}, ("EGL",), None),
        ({"MUJOCO_GL": "osmesa"}, ("EGL",), None),  # the user's choice stands
        ({"DISPLAY": ""}, ("EGL",), "egl"),  # an empty DISPLAY is no display
    ],
)
def test_the_backend_choice(environ, found, backend):
    assert headless_backend(dict(environ), libraries(*found)) == backend


def test_choosing_sets_pyopengl_too_but_keeps_what_the_user_set():
    env = {}
    assert choose_headless_gl(env, libraries("EGL")) == "egl"
    assert env == {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}
    env = {"PYOPENGL_PLATFORM": "osmesa"}
    choose_headless_gl(env, libraries("OSMesa"))
    assert env == {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"}
    env = {"MUJOCO_GL": "glfw"}
    assert choose_headless_gl(env, libraries("EGL")) == "glfw" and env == {"MUJOCO_GL": "glfw"}


def run_python(code: str, **env) -> subprocess.CompletedProcess:
    base = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "MUJOCO_GL")}
    return subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        env={**base, **env},
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_importing_the_robot_without_a_display_picks_the_backend_quietly():
    out = run_python(
        "import os, embodyrl.robots.go2.model as m; m.build_mjcf(); "
        "import dm_control._render as r; print(os.environ.get('MUJOCO_GL'), r.BACKEND)"
    )
    assert out.returncode == 0, out.stderr[-2000:]
    # mujoco renders with the chosen backend; dm_control's own renderer stays off
    assert out.stdout.split() == [str(headless_backend({})), "off"]
    assert "GLFW" not in out.stderr and "DISPLAY" not in out.stderr


@pytest.mark.skipif(importlib.util.find_spec("triton") is None, reason="triton not installed")
def test_egl_then_triton_does_not_crash():
    """With MUJOCO_GL=egl, building the robot and rendering a frame before triton is imported
    segfaulted (rc 139) with the CUDA wheels of torch."""
    out = run_python(
        "from embodyrl.tasks.factory import make_env\n"
        "from embodyrl.eval.video import record_episode\n"
        "from embodyrl.modules import URMAConfig, make_urma_actor\n"
        "env = make_env(1, seed=0)\n"
        "cfg = URMAConfig(latent_dim=8, mask_dim=4, core_sizes=(16,), decoder_hidden=8,"
        " critic_sizes=(16,))\n"
        "record_episode(env, make_urma_actor(cfg, spec=env.action_spec), num_steps=1,"
        " width=16, height=12)\n"
        "import torch._dynamo, triton\n"
        "print('ok')\n",
        MUJOCO_GL="egl",
    )
    assert out.returncode == 0 and out.stdout.strip() == "ok", (out.returncode, out.stderr[-2000:])
