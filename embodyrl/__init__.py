"""embodyrl: TorchRL components for quadruped locomotion that adapts online to a changing body."""

import ctypes.util as _ctypes_util
import os as _os

# Headless rendering: use OSMesa when its library is installed (Debian: libosmesa6), else
# leave MUJOCO_GL unset so dm_control picks what works. Forcing osmesa without the library
# breaks ``import mujoco``.
if "MUJOCO_GL" not in _os.environ and _ctypes_util.find_library("OSMesa"):
    _os.environ["MUJOCO_GL"] = "osmesa"
    _os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

__version__ = "0.1.0"
