"""The Go2 velocity-tracking task as a batched TorchRL env."""

from embodyrl.envs.config import (
    CommandConfig,
    Go2EnvConfig,
    ObservationScales,
    RewardConfig,
    SensorNoiseConfig,
)
from embodyrl.envs.go2_env import Go2Env

__all__ = [
    "CommandConfig",
    "Go2Env",
    "Go2EnvConfig",
    "ObservationScales",
    "RewardConfig",
    "SensorNoiseConfig",
]
