"""embodyrl: TorchRL components for quadruped locomotion that adapts online to a changing body."""

from embodyrl.gl import choose_headless_gl as _choose_headless_gl
from embodyrl.gl import import_mjcf as _import_mjcf
from embodyrl.omp import choose_wait_policy as _choose_wait_policy

# torch's OpenMP threads sleep between parallel regions instead of spinning on the cores that
# MuJoCo's threads need (embodyrl/omp.py); set before anything imports torch, never overriding.
_choose_wait_policy()

# Headless rendering: before anything imports mujoco, pick EGL (then OSMesa) when there is no
# display and MUJOCO_GL is unset. Under EGL, dm_control is imported now with its renderer off:
# its EGL display would make a later `import triton` segfault (embodyrl/gl.py).
if _choose_headless_gl() == "egl":
    _import_mjcf()

__version__ = "0.1.0"
