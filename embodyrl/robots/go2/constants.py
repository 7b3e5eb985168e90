"""Unitree Go2 constants: joint order, nominal pose, limits, control and body-tree numbers.

All values are module-level immutable tuples or floats. The numbers come from the published
Go2 figures: the MuJoCo Menagerie ``unitree_go2`` model (``go2.xml``: masses, inertias, body
offsets, joint ranges, motor torque limits, armature and friction) and the paper (PD gains
Kp 20 / Kd 0.5, action scale, 50 Hz control, the 15 rad/s hardware limit). Lengths in
metres, angles in radians, masses in kg.
"""

from __future__ import annotations

import math

# --------------------------------------------------------------------------------------------
# Joint naming and order
# --------------------------------------------------------------------------------------------
LEG_NAMES: tuple[str, ...] = ("FL", "FR", "RL", "RR")
"""Legs in the canonical order: front-left, front-right, rear-left, rear-right."""

JOINT_KINDS: tuple[str, ...] = ("hip", "thigh", "calf")
"""Joints of one leg, from the trunk outwards: hip abduction, thigh (hip pitch), calf (knee)."""

JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{kind}" for leg in LEG_NAMES for kind in JOINT_KINDS)
"""The 12 actuated joints in the canonical order ``FL_hip, FL_thigh, FL_calf, FR_hip, ...``.

MJCF joints and actuators carry exactly these names, in this order."""

NUM_JOINTS: int = len(JOINT_NAMES)
"""Number of actuated joints (12)."""

# --------------------------------------------------------------------------------------------
# Nominal pose and limits (per joint, canonical order)
# --------------------------------------------------------------------------------------------
_HOME_LEG = (0.0, 0.9, -1.8)
HOME_POSE: tuple[float, ...] = _HOME_LEG * len(LEG_NAMES)
"""Nominal standing joint positions (rad): hip 0, thigh 0.9, calf -1.8 for every leg."""

HIP_RANGE: tuple[float, float] = (-1.0472, 1.0472)
FRONT_THIGH_RANGE: tuple[float, float] = (-1.5708, 3.4907)
REAR_THIGH_RANGE: tuple[float, float] = (-0.5236, 4.5379)
CALF_RANGE: tuple[float, float] = (-2.7227, -0.83776)


def _leg_ranges(leg: str) -> tuple[tuple[float, float], ...]:
    thigh = FRONT_THIGH_RANGE if leg.startswith("F") else REAR_THIGH_RANGE
    return (HIP_RANGE, thigh, CALF_RANGE)


JOINT_RANGES: tuple[tuple[float, float], ...] = tuple(
    r for leg in LEG_NAMES for r in _leg_ranges(leg)
)
"""Joint position ranges (lo, hi) in rad, canonical order (front and rear thighs differ)."""

HIP_TORQUE_LIMIT: float = 23.7
THIGH_TORQUE_LIMIT: float = 23.7
CALF_TORQUE_LIMIT: float = 45.43
TORQUE_LIMITS: tuple[float, ...] = (
    HIP_TORQUE_LIMIT,
    THIGH_TORQUE_LIMIT,
    CALF_TORQUE_LIMIT,
) * len(LEG_NAMES)
"""Symmetric actuator torque limits (N m), canonical order (the Menagerie motor limits)."""

VELOCITY_LIMIT: float = 30.0
"""Joint velocity limit used by training setups (rad/s)."""

HARDWARE_VELOCITY_LIMIT: float = 15.0
"""The paper's hardware failure criterion: any joint faster than this (rad/s)."""

# --------------------------------------------------------------------------------------------
# Control and simulation
# --------------------------------------------------------------------------------------------
KP: float = 20.0
"""Nominal PD stiffness (N m / rad) of the paper's position controller."""

KD: float = 0.5
"""Nominal PD damping (N m s / rad)."""

ACTION_SCALE: float = 0.3
"""Policy action scale: target = HOME_POSE + ACTION_SCALE * action."""

SIM_DT: float = 0.005
"""Physics timestep (s)."""

N_SUBSTEPS: int = 4
"""Physics steps per policy step (policy at 1 / (SIM_DT * N_SUBSTEPS) = 50 Hz)."""

# --------------------------------------------------------------------------------------------
# Joint passive properties (see model.py for the reasoning behind JOINT_DAMPING)
# --------------------------------------------------------------------------------------------
JOINT_ARMATURE: float = 0.01
"""Reflected rotor inertia added to each joint (kg m^2), as in the Menagerie model."""

JOINT_FRICTIONLOSS: float = 0.2
"""Dry joint friction (N m), as in the Menagerie model."""

JOINT_DAMPING: float = 0.1
"""Passive viscous joint damping (N m s / rad). Lower than Menagerie's 2 because the PD's own
Kd (0.5) provides the damping; 0.1 is a small gearbox/motor viscous loss."""

# --------------------------------------------------------------------------------------------
# Body tree (front-left leg values; model.py mirrors the signs for the other legs)
# --------------------------------------------------------------------------------------------
TRUNK_MASS: float = 6.921
"""Trunk (base) mass (kg), without battery (Menagerie value)."""

TRUNK_INERTIAL_POS: tuple[float, float, float] = (0.021112, 0.0, -0.005366)
TRUNK_INERTIA: tuple[float, float, float] = (0.107027, 0.0980771, 0.0244531)

HIP_MASS: float = 0.678
THIGH_MASS: float = 1.152
CALF_MASS: float = 0.241352
LEG_MASS: float = HIP_MASS + THIGH_MASS + CALF_MASS
"""Mass of one leg (kg): 2.071352."""

TOTAL_MASS: float = 15.206
"""Total robot mass (kg): trunk 6.921 + 4 legs x 2.071352.

We use the MuJoCo Menagerie mass without the battery (the paper quotes 15.7 kg with battery).
The exact sum of the parts is ``TRUNK_MASS + 4 * LEG_MASS`` = 15.206408."""

# Front-left values; x sign flips for rear legs, y sign flips for right legs (see model.py).
HIP_POS: tuple[float, float, float] = (0.1934, 0.0465, 0.0)
"""Hip body position in the trunk frame for the front-left leg."""
HIP_INERTIAL_POS: tuple[float, float, float] = (-0.0054, 0.00194, -0.000105)
HIP_INERTIA: tuple[float, float, float] = (0.00088403, 0.000596003, 0.000479967)

THIGH_POS: tuple[float, float, float] = (0.0, 0.0955, 0.0)
"""Thigh body position in the hip frame for a left leg."""
THIGH_INERTIAL_POS: tuple[float, float, float] = (-0.00374, -0.0223, -0.0327)
THIGH_INERTIA: tuple[float, float, float] = (0.00594973, 0.00584149, 0.000878787)

THIGH_LENGTH: float = 0.213
"""Distance thigh joint -> calf joint (m), along the thigh's -z."""
CALF_POS: tuple[float, float, float] = (0.0, 0.0, -THIGH_LENGTH)
CALF_INERTIAL_POS: tuple[float, float, float] = (0.00629595, -0.000622121, -0.141417)
CALF_INERTIA: tuple[float, float, float] = (0.0014901, 0.00146356, 5.31397e-5)

FOOT_POS: tuple[float, float, float] = (-0.002, 0.0, -0.213)
"""Foot sphere centre in the calf frame."""

FOOT_RADIUS: float = 0.022
"""Foot sphere radius (m)."""

IMU_POS: tuple[float, float, float] = (-0.02557, 0.0, 0.04232)
"""IMU site position in the trunk frame."""

TRUNK_HALF_SIZE: tuple[float, float, float] = (0.1881, 0.04675, 0.057)
"""Half-sizes of the trunk collision box."""

PAYLOAD_POS: tuple[float, float, float] = (0.0, 0.0, TRUNK_HALF_SIZE[2])
"""Payload attachment site: centre of the trunk box's top face."""


def _standing_height() -> float:
    """Trunk-origin height above the floor in HOME_POSE with the feet touching the floor.

    Hips and thighs sit at the trunk's height (their z offsets are 0) and the hip angle is 0,
    so only the sagittal chain matters. A rotation by angle a about +y maps (x, z) to
    (x cos a + z sin a, -x sin a + z cos a).
    """
    thigh = HOME_POSE[1]
    knee = thigh + HOME_POSE[2]  # absolute calf pitch

    def rot_z(x: float, z: float, a: float) -> float:
        return -x * math.sin(a) + z * math.cos(a)

    z_knee = rot_z(CALF_POS[0], CALF_POS[2], thigh)
    z_foot = z_knee + rot_z(FOOT_POS[0], FOOT_POS[2], knee)
    return -z_foot + FOOT_RADIUS


STANDING_HEIGHT: float = _standing_height()
"""Trunk height (m) in HOME_POSE with rigid joints and feet on the floor, by forward
kinematics from the constants above (about 0.2885 m; the facts quote "about 0.29 m")."""
