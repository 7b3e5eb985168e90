"""Configuration of the Go2 velocity-tracking task (plain dataclasses, Hydra-friendly)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from embodyrl.envs.checks import check_bool, check_count, check_number
from embodyrl.robots.go2 import constants as go2
from embodyrl.sim.factory import BACKENDS

_WARP_DEVICE = re.compile(r"cpu|cuda(:\d+)?")

#: Largest command component accepted (m/s or rad/s): far beyond what a Go2 can follow.
MAX_COMMAND = 5.0


@dataclass
class CommandConfig:
    """Velocity commands: uniform ranges, resampled at random times, sometimes zero, and
    with ``axis_only_prob`` non-zero on one axis only (lateral walking, turning in place)."""

    vx: tuple[float, float] = (-1.0, 1.0)
    vy: tuple[float, float] = (-0.5, 0.5)
    yaw_rate: tuple[float, float] = (-1.0, 1.0)
    resample_prob: float = 0.002  # per env per control step (mean interval 10 s)
    zero_prob: float = 0.05  # probability that a sampled command is all zero
    deadband: float = 0.02  # components smaller than this are set to zero
    axis_only_prob: float = 0.0  # probability that only one (uniformly chosen) axis is kept

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Raise naming the field, its value and what is allowed."""
        for name in ("vx", "vy", "yaw_rate"):
            lo_hi = getattr(self, name)
            if isinstance(lo_hi, str) or len(lo_hi) != 2:
                raise ValueError(f"commands.{name} must be (low, high), got {lo_hi!r}")
            lo = check_number(f"commands.{name}[0]", lo_hi[0], -MAX_COMMAND, MAX_COMMAND)
            hi = check_number(f"commands.{name}[1]", lo_hi[1], -MAX_COMMAND, MAX_COMMAND)
            if lo > hi:
                raise ValueError(f"commands.{name}={tuple(lo_hi)} is inverted: need low <= high")
        for name in ("resample_prob", "zero_prob", "axis_only_prob"):
            check_number(f"commands.{name}", getattr(self, name), 0.0, 1.0)
        check_number("commands.deadband", self.deadband, 0.0, 1.0)


#: Default reward term scales: the paper's table "Reward terms" first, then small
#: regularisers from the works it builds on, then the hardware speed penalty and the
#: world-frame heading term (both off).
DEFAULT_REWARD_SCALES: dict[str, float] = {
    "tracking_xy": 2.0,
    "tracking_yaw": 1.0,
    "pitch_roll": -5.0,
    "base_height": -30.0,
    "base_z_velocity": -2.0,
    "air_time": 0.2,
    "stand_still": -5.0,
    "joint_limit": -200.0,
    "joint_torque_limit": -200.0,
    "joint_velocity_limit": -10.0,
    "action_rate": -0.01,
    "torques": -2e-4,
    "roll_pitch_rate": -0.05,
    "hardware_joint_speed": 0.0,
    "heading": 0.0,
    "heading_drift": 0.0,
}


@dataclass
class RewardConfig:
    """Reward term scales (each multiplied by the control dt) and term parameters.

    ``scales`` given at construction is merged into :data:`DEFAULT_REWARD_SCALES`: a partial
    mapping (e.g. ``{"hardware_joint_speed": -2.0}``) changes only the terms it names, and a
    scale of 0 switches a term off explicitly. Unknown term names are kept here and refused
    by the env (``rewards.check_reward_config``, which knows the terms).
    """

    scales: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_REWARD_SCALES))
    tracking_sigma: float = 0.25
    base_height_target: float = 0.28
    air_time_target: float = 0.5
    soft_limit_fraction: float = 0.9
    hardware_speed_limit: float = go2.HARDWARE_VELOCITY_LIMIT  # rad/s, the paper's failure rule
    hardware_speed_soft: float = 0.8  # hardware_joint_speed penalises |qdot| above soft * limit
    heading_sigma: float = 0.1  # rad^2: a 0.3-rad heading drift keeps 41 % of ``heading``
    clip_at_zero: bool = True  # clip the total reward at >= 0, as the URMA works do

    def __post_init__(self) -> None:
        if not isinstance(self.scales, Mapping):
            raise TypeError(
                f"rewards.scales must be a mapping of term name to scale, got {self.scales!r}"
            )
        # A mapping naming every default term stays exactly as given (its order is the
        # summation order); a partial one is laid over the defaults, in their order.
        given = dict(self.scales)
        partial = not set(DEFAULT_REWARD_SCALES) <= set(given)
        self.scales = {**DEFAULT_REWARD_SCALES, **given} if partial else given
        self.check()

    def check(self) -> None:
        """Raise naming the field, its value and what is allowed (term names: rewards.py)."""
        for name, scale in self.scales.items():
            check_number(f"rewards.scales.{name}", scale, -1e4, 1e4)
        check_number("rewards.tracking_sigma", self.tracking_sigma, 0.0, 10.0, low_open=True)
        check_number("rewards.base_height_target", self.base_height_target, 0.0, 1.0)
        check_number("rewards.air_time_target", self.air_time_target, 0.0, 5.0)
        check_number("rewards.soft_limit_fraction", self.soft_limit_fraction, 0.0, 1.0)
        check_number(
            "rewards.hardware_speed_limit", self.hardware_speed_limit, 0.0, 100.0, low_open=True
        )
        check_number(
            "rewards.hardware_speed_soft", self.hardware_speed_soft, 0.0, 1.0, low_open=True
        )
        check_number("rewards.heading_sigma", self.heading_sigma, 0.0, 10.0, low_open=True)
        check_bool("rewards.clip_at_zero", self.clip_at_zero)


@dataclass
class ObservationScales:
    """Multipliers that bring each observation to O(1)."""

    joint_pos: float = 1.0
    joint_vel: float = 0.05
    ang_vel: float = 0.25
    lin_vel: float = 2.0
    command: tuple[float, float, float] = (2.0, 2.0, 0.25)

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        for name in ("joint_pos", "joint_vel", "ang_vel", "lin_vel"):
            check_number(f"obs_scales.{name}", getattr(self, name), 0.0, 100.0, low_open=True)
        if isinstance(self.command, str) or len(self.command) != 3:
            raise ValueError(f"obs_scales.command must be 3 numbers, got {self.command!r}")
        for i, v in enumerate(self.command):
            check_number(f"obs_scales.command[{i}]", v, 0.0, 100.0, low_open=True)


@dataclass
class SensorNoiseConfig:
    """Gaussian noise on the policy's proprioception, std in physical units (off by default).

    Defaults (reasoning in docs/env.md): joint encoders 0.01 rad, joint velocity (finite
    differences of the encoder) 0.5 rad/s, IMU gyro 0.1 rad/s, projected gravity (IMU
    attitude estimate) 0.03 per component (about 1.7 degrees).
    """

    enabled: bool = False
    joint_pos: float = 0.01  # rad
    joint_vel: float = 0.5  # rad/s
    ang_vel: float = 0.1  # rad/s
    gravity: float = 0.03  # unit-vector components

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        check_bool("sensor_noise.enabled", self.enabled)
        for name, high in NOISE_STD_BOUNDS.items():
            check_number(f"sensor_noise.{name}", getattr(self, name), 0.0, high)


#: Largest accepted noise std per signal: far beyond any working sensor, below nonsense.
NOISE_STD_BOUNDS = {"joint_pos": 0.5, "joint_vel": 20.0, "ang_vel": 5.0, "gravity": 0.5}


@dataclass
class Go2EnvConfig:
    """Everything that defines the task apart from the embodiment."""

    episode_length: int = 1000  # control steps (20 s at 50 Hz)
    n_substeps: int = go2.N_SUBSTEPS
    action_scale: float = go2.ACTION_SCALE
    action_clip: float = 4.0  # actions are clipped to +-action_clip before scaling
    floor_friction: float = 1.0
    fall_tilt_cos: float = 0.5  # fall when the trunk's up axis is tilted past 60 degrees
    fall_height: float = 0.12  # ... or the trunk sinks below this height (m)
    init_height_clearance: float = 0.01  # feet start this far above the floor (m)
    terminate_above_joint_speed: float | None = None  # rad/s; None: no speed termination
    # False: a scaled joint range is only the joint's physical limit (targets keep the full
    # mechanical range and press the joint against its limit, as on the paper's hardware).
    clamp_targets_to_joint_range: bool = True
    # True: the critic's privileged observation also carries the world-frame heading drift
    # (sin e, 1 - cos e), so the value of a drifting state is observable to it.
    privileged_heading: bool = False
    # Steps of the interaction-history window (embodyrl.adaptation.HistoryWindow) the env
    # factory appends to the observation, for a policy that reads it (the implicit policy);
    # None: no window.
    history_window: int | None = None
    # Simulator (docs/gpu.md): "mujoco_cpu" (MuJoCo's C engine) or "warp" (MuJoCo Warp, which
    # runs on warp_device: "cpu", "cuda" or "cuda:K").
    backend: str = "mujoco_cpu"
    warp_device: str = "cpu"
    # True: every step is made of device ops only, with no host read (for CUDA; the
    # "sync-free" step, docs/gpu.md); False: the step branches on a few host reads (the CPU
    # path); "auto": True when the env's tensors live on a GPU.
    sync_free: bool | str = "auto"
    commands: CommandConfig = field(default_factory=CommandConfig)
    rewards: RewardConfig = field(default_factory=RewardConfig)
    obs_scales: ObservationScales = field(default_factory=ObservationScales)
    sensor_noise: SensorNoiseConfig = field(default_factory=SensorNoiseConfig)

    def __post_init__(self) -> None:
        self.check()

    def check(self) -> None:
        """Check every field and sub-config (also after in-place edits: the env calls it)."""
        check_count("episode_length", self.episode_length)
        check_count("n_substeps", self.n_substeps)
        check_number("action_scale", self.action_scale, 0.0, 2.0, low_open=True)
        check_number("action_clip", self.action_clip, 0.0, 100.0, low_open=True)
        check_number("floor_friction", self.floor_friction, 0.0, 5.0)
        check_number("fall_tilt_cos", self.fall_tilt_cos, -1.0, 1.0)
        check_number("fall_height", self.fall_height, 0.0, 1.0)
        check_number("init_height_clearance", self.init_height_clearance, 0.0, 0.5)
        check_bool("clamp_targets_to_joint_range", self.clamp_targets_to_joint_range)
        check_bool("privileged_heading", self.privileged_heading)
        if self.history_window is not None:
            check_count("history_window", self.history_window)
        if self.backend not in BACKENDS:
            raise ValueError(f"backend={self.backend!r} is unknown; allowed: {sorted(BACKENDS)}")
        if self.sync_free != "auto":
            check_bool("sync_free (true, false or 'auto')", self.sync_free)
        if not isinstance(self.warp_device, str) or not _WARP_DEVICE.fullmatch(self.warp_device):
            raise ValueError(
                f"warp_device={self.warp_device!r} is not a Warp device; allowed: 'cpu', "
                "'cuda' or 'cuda:K' (K a GPU index)"
            )
        if self.terminate_above_joint_speed is not None:
            check_number(
                "terminate_above_joint_speed", self.terminate_above_joint_speed, 0.0, low_open=True
            )
        for sub in (self.commands, self.rewards, self.obs_scales, self.sensor_noise):
            sub.check()
