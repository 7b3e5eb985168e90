"""Unitree Go2 robot model: constants (joint order, pose, limits) and the MJCF builder."""

from embodyrl.robots.go2 import constants
from embodyrl.robots.go2.constants import (
    ACTION_SCALE,
    HOME_POSE,
    JOINT_NAMES,
    JOINT_RANGES,
    KD,
    KP,
    LEG_NAMES,
    N_SUBSTEPS,
    NUM_JOINTS,
    SIM_DT,
    STANDING_HEIGHT,
    TORQUE_LIMITS,
)
from embodyrl.robots.go2.model import (
    attach_payload,
    build_mjcf,
    build_model,
    home_qpos,
    reset_to_home,
    sensor_slice,
    termination_bodies,
)

__all__ = [
    "ACTION_SCALE",
    "HOME_POSE",
    "JOINT_NAMES",
    "JOINT_RANGES",
    "KD",
    "KP",
    "LEG_NAMES",
    "NUM_JOINTS",
    "N_SUBSTEPS",
    "SIM_DT",
    "STANDING_HEIGHT",
    "TORQUE_LIMITS",
    "attach_payload",
    "build_mjcf",
    "build_model",
    "constants",
    "home_qpos",
    "reset_to_home",
    "sensor_slice",
    "termination_bodies",
]
