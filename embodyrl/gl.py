"""Headless OpenGL for MuJoCo: which backend to render with, and the import order that keeps
EGL from crashing a CUDA build of torch.

``import embodyrl`` calls :func:`choose_headless_gl` before anything imports mujoco: without
a display (no ``DISPLAY``/``WAYLAND_DISPLAY``) and with ``MUJOCO_GL`` unset it sets
``MUJOCO_GL=egl`` where libEGL is installed, else ``osmesa`` where libOSMesa is; with a display
it leaves GLFW to MuJoCo. A ``MUJOCO_GL`` the user set is never changed.

The EGL + triton crash: initialising EGL loads Mesa's driver and its LLVM; importing triton
(bundled with the CUDA wheels of torch, imported by ``torch._dynamo``) after that segfaults
(``import dm_control.mjcf; import triton`` with ``MUJOCO_GL=egl``: rc 139). Triton imported
first is fine. So (1) :func:`import_mjcf` imports dm_control with its renderer off (dm_control
makes an EGL display at import time; we render with ``mujoco.Renderer``, never through
dm_control), and (2) :func:`before_first_context` imports triton, where installed, before the
first EGL context is made (``embodyrl.eval.video`` calls it).
"""

from __future__ import annotations

import ctypes.util
import importlib
import importlib.util
import os
import sys
from collections.abc import Callable, MutableMapping
from types import ModuleType

#: (MUJOCO_GL value, library name for ctypes.util.find_library), in order of preference.
HEADLESS_BACKENDS: tuple[tuple[str, str], ...] = (("egl", "EGL"), ("osmesa", "OSMesa"))


def headless_backend(
    environ: MutableMapping[str, str] | None = None,
    find_library: Callable[[str], str | None] = ctypes.util.find_library,
) -> str | None:
    """The ``MUJOCO_GL`` to set: None where it is set already or a display exists, else the
    first of :data:`HEADLESS_BACKENDS` whose library is installed (None if neither is)."""
    environ = os.environ if environ is None else environ
    if "MUJOCO_GL" in environ or environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return None
    return next((name for name, lib in HEADLESS_BACKENDS if find_library(lib)), None)


def choose_headless_gl(
    environ: MutableMapping[str, str] | None = None,
    find_library: Callable[[str], str | None] = ctypes.util.find_library,
) -> str | None:
    """Set ``MUJOCO_GL`` (and PyOpenGL's platform) to :func:`headless_backend`'s choice;
    returns the ``MUJOCO_GL`` now in force (None: MuJoCo's default, GLFW)."""
    environ = os.environ if environ is None else environ
    backend = headless_backend(environ, find_library)
    if backend is not None:
        environ["MUJOCO_GL"] = backend
        environ.setdefault("PYOPENGL_PLATFORM", backend)
    return environ.get("MUJOCO_GL")


def import_mjcf() -> ModuleType:
    """``dm_control.mjcf``, imported with dm_control's renderer off (no EGL display, no GLFW
    warning without a display); mujoco is imported first, so its own backend is unchanged."""
    if "dm_control.mjcf" not in sys.modules:
        import mujoco  # noqa: F401  (reads MUJOCO_GL now, before the switch below)

        old = os.environ.get("MUJOCO_GL")
        os.environ["MUJOCO_GL"] = "disable"
        try:
            importlib.import_module("dm_control.mjcf")
        finally:
            if old is None:
                del os.environ["MUJOCO_GL"]
            else:
                os.environ["MUJOCO_GL"] = old
    return sys.modules["dm_control.mjcf"]


def before_first_context() -> None:
    """Import triton (where installed) before an EGL context loads Mesa's LLVM; a no-op for
    other backends, without triton, or once it is imported."""
    if os.environ.get("MUJOCO_GL") != "egl" or "triton" in sys.modules:
        return
    if importlib.util.find_spec("triton") is not None:
        importlib.import_module("triton")


__all__ = [
    "HEADLESS_BACKENDS",
    "before_first_context",
    "choose_headless_gl",
    "headless_backend",
    "import_mjcf",
]
