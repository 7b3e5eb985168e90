"""embodyrl: TorchRL components for quadruped locomotion that adapts online to a changing body."""
import os as _os

# Headless by default: dm_control and mujoco pick their GL backend at import time.
_os.environ.setdefault("MUJOCO_GL", "osmesa")

__version__ = "0.1.0"
