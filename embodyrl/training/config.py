"""Typed, validated configs of a PPO run: every field's default and allowed values live here.

``TrainConfig.from_cfg(cfg)`` turns the recipe's Hydra config into dataclasses and checks every
value before anything is built, so a bad setting fails before the first env step with a
message naming the key, the value and what is allowed. The ``env``, ``model``,
``randomization`` and ``eval`` sections stay plain mappings here: their owners validate them
(``Go2EnvConfig``, ``URMAConfig``, ``EmbodimentRandomization``, the evaluator).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from embodyrl.config_utils import dataclass_from_dict, to_plain
from embodyrl.logging import WANDB_MODES
from embodyrl.training.lr_schedule import SCHEDULES as LR_SCHEDULES

__all__ = [
    "BlowupConfig",
    "CheckpointConfig",
    "LoggingConfig",
    "PPOConfig",
    "TrainConfig",
]

BF16_MODES = ("auto", True, False)


def _fail(key: str, value: Any, allowed: str) -> None:
    raise ValueError(f"bad config value {key}={value!r}: allowed {allowed}")


def check_int(key: str, value: Any, minimum: int, optional: bool = False) -> None:
    """``value`` is an int (not a bool) >= ``minimum`` (or ``None`` when ``optional``)."""
    if optional and value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        _fail(key, value, f"an integer >= {minimum}" + (" or null" if optional else ""))


def check_float(
    key: str,
    value: Any,
    low: float,
    high: float = math.inf,
    *,
    low_open: bool = False,
    optional: bool = False,
) -> None:
    """``value`` is a finite real in ``[low, high]`` (``(low, high]`` when ``low_open``)."""
    if optional and value is None:
        return
    is_real = isinstance(value, int | float) and not isinstance(value, bool)
    above = is_real and (value > low if low_open else value >= low)
    if not (is_real and math.isfinite(value) and above and value <= high):
        interval = f"{'(' if low_open else '['}{low}, {high}]"
        _fail(key, value, f"a number in {interval}" + (" or null" if optional else ""))


def check_choice(key: str, value: Any, choices: tuple) -> None:
    """``value`` is one of ``choices`` (of the same type: ``1`` is not ``True``)."""
    if not any(value == c and type(value) is type(c) for c in choices):
        _fail(key, value, f"one of {list(choices)}")


@dataclass
class PPOConfig:
    """Clipped PPO with GAE and an adaptive (KL-driven) learning rate."""

    epochs: int = 3
    """passes over each collected batch"""
    minibatches: int = 4
    """minibatches per pass (must divide num_envs * steps_per_env)"""
    lr: float = 1.0e-3
    """initial Adam learning rate"""
    lr_schedule: str = "adaptive"
    """adaptive (KL-driven) | linear (to min_lr over the run) | constant"""
    target_kl: float = 0.01
    """the KL the adaptive schedule aims for"""
    min_lr: float = 1.0e-5
    """lower bound of the learning rate"""
    max_lr: float = 1.0e-2
    """upper bound of the learning rate"""
    clip_epsilon: float = 0.2
    """PPO ratio clipping"""
    clip_value: float | None = 0.2
    """value-function clipping (null: none)"""
    entropy_coeff: float = 0.01
    """weight of the entropy bonus"""
    critic_coeff: float = 1.0
    """weight of the value loss"""
    gamma: float = 0.99
    """discount"""
    lmbda: float = 0.95
    """GAE lambda"""
    max_grad_norm: float = 1.0
    """gradient-norm clipping"""
    bf16_learn: bool | str = "auto"
    """bfloat16 autocast in the update: auto = only on CPUs with fast bf16"""
    bf16_collect: bool | str = "auto"
    """bfloat16 autocast of the actor while collecting: auto as above"""

    def __post_init__(self) -> None:
        check_int("ppo.epochs", self.epochs, 1)
        check_int("ppo.minibatches", self.minibatches, 1)
        check_choice("ppo.lr_schedule", self.lr_schedule, LR_SCHEDULES)
        for name in ("lr", "target_kl", "min_lr", "max_lr", "max_grad_norm"):
            check_float(f"ppo.{name}", getattr(self, name), 0.0, low_open=True)
        if self.max_lr < self.min_lr:
            _fail("ppo.max_lr", self.max_lr, f"a number >= ppo.min_lr = {self.min_lr}")
        check_float("ppo.clip_epsilon", self.clip_epsilon, 0.0, 1.0, low_open=True)
        check_float("ppo.clip_value", self.clip_value, 0.0, low_open=True, optional=True)
        check_float("ppo.entropy_coeff", self.entropy_coeff, 0.0)
        check_float("ppo.critic_coeff", self.critic_coeff, 0.0)
        check_float("ppo.gamma", self.gamma, 0.0, 1.0)
        check_float("ppo.lmbda", self.lmbda, 0.0, 1.0)
        check_choice("ppo.bf16_learn", self.bf16_learn, BF16_MODES)
        check_choice("ppo.bf16_collect", self.bf16_collect, BF16_MODES)


@dataclass
class CheckpointConfig:
    """When checkpoints are written and how many are kept."""

    every: int = 10
    """iterations between checkpoints (one is also written before the first and at the end)"""
    keep_last: int = 3
    """numbered checkpoints kept besides latest.pt"""
    keep_every: int | None = None
    """also keep every checkpoint whose iteration is a multiple of this, for good (the
    candidates of ``experiments/checkpoint_selection/run.py``); null: none beyond ``keep_last``"""

    def __post_init__(self) -> None:
        check_int("checkpoint.every", self.every, 1)
        check_int("checkpoint.keep_last", self.keep_last, 1)
        check_int("checkpoint.keep_every", self.keep_every, 1, optional=True)


@dataclass
class LoggingConfig:
    """Where metrics go: run_dir/metrics.csv always, plus a W&B run."""

    project: str = "embodyrl"
    """W&B project"""
    wandb_mode: str = "offline"
    """offline (no network; `wandb sync` later) | online | disabled"""

    def __post_init__(self) -> None:
        check_choice("logging.wandb_mode", self.wandb_mode, WANDB_MODES)
        if not isinstance(self.project, str) or not self.project:
            _fail("logging.project", self.project, "a non-empty string")


@dataclass
class BlowupConfig:
    """Escalation of physics blow-ups (env resets per env step, ``Go2Env.blowup_count``)."""

    warn_rate: float = 0.01
    """warn when an iteration's blow-ups per env step reach this rate"""
    fail_after: int = 20
    """stop with an error (after a checkpoint) when this many iterations in a row reach
    warn_rate (0: never stop)"""

    def __post_init__(self) -> None:
        check_float("blowup.warn_rate", self.warn_rate, 0.0, 1.0, low_open=True)
        check_int("blowup.fail_after", self.fail_after, 0)


@dataclass
class TrainConfig:
    """One PPO run of the recipe ``recipes/ppo_urma.py``."""

    seed: int = 0
    """seed of torch, the envs and the randomisation"""
    run_name: str = "ppo_urma"
    """name of the run (folder under runs/, W&B display name)"""
    num_envs: int = 1024
    """parallel training envs"""
    steps_per_env: int = 24
    """control steps per env per iteration (frames per iteration = num_envs * this)"""
    total_frames: int = 30_000_000
    """stop after this many frames"""
    max_minutes: float | None = 15.0
    """also stop (and checkpoint) after this much wall clock, all sessions (null: no limit)"""
    stop_at_criteria: bool = False
    """also stop at the first evaluation that meets eval.criteria (the evaluator's
    ``eval/criteria_met``), e.g. the walking criteria"""
    threads: int | None = None
    """torch threads (null: torch's default)"""
    resume: str | None = None
    """checkpoint to continue (same run, same logs, the checkpoint's config)"""
    init_from: str | None = None
    """checkpoint whose actor and critic start a new run"""
    env: dict = field(default_factory=dict)
    """overrides of embodyrl.envs.Go2EnvConfig (validated there)"""
    randomization: dict | None = None
    """kwargs of EmbodimentRandomization (null: the nominal Go2)"""
    model: dict = field(default_factory=dict)
    """overrides of embodyrl.modules.URMAConfig (validated there)"""
    implicit: dict | None = None
    """the implicit policy's history encoder (embodyrl.modules.implicit.ImplicitConfig, its
    window is env.history_window; validated there); null: URMA told its description"""
    eval: dict = field(default_factory=dict)
    """the evaluator's config (validated by the evaluator the recipe builds)"""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """the PPO update"""
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    """checkpoint schedule"""
    logging: LoggingConfig = field(default_factory=LoggingConfig)
    """metric logging"""
    blowup: BlowupConfig = field(default_factory=BlowupConfig)
    """blow-up escalation"""

    def __post_init__(self) -> None:
        check_int("seed", self.seed, 0)
        check_int("num_envs", self.num_envs, 1)
        check_int("steps_per_env", self.steps_per_env, 1)
        check_int("total_frames", self.total_frames, 1)
        check_float("max_minutes", self.max_minutes, 0.0, low_open=True, optional=True)
        check_int("threads", self.threads, 1, optional=True)
        if not isinstance(self.stop_at_criteria, bool):
            _fail("stop_at_criteria", self.stop_at_criteria, "true or false")
        if self.stop_at_criteria and not (self.eval or {}).get("criteria"):
            _fail(
                "stop_at_criteria",
                self.stop_at_criteria,
                "false unless eval.criteria names a condition set with criteria "
                "(e.g. eval.criteria=nominal_commands, the walking criteria)",
            )
        if self.resume and self.init_from:
            _fail(
                "init_from",
                self.init_from,
                "null when resume is given (resume continues a run, init_from starts one)",
            )
        frames = self.frames_per_batch
        if frames % self.ppo.minibatches:
            _fail(
                "ppo.minibatches",
                self.ppo.minibatches,
                f"a divisor of num_envs * steps_per_env = {frames}",
            )

    @property
    def frames_per_batch(self) -> int:
        return self.num_envs * self.steps_per_env

    @classmethod
    def from_cfg(cls, cfg: Any) -> TrainConfig:
        """Validate a Hydra/plain config (``hydra`` key ignored)."""
        values = dict(to_plain(cfg) or {})
        values.pop("hydra", None)
        return dataclass_from_dict(cls, values)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
