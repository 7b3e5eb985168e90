"""Everything a PPO run's future depends on, as one checkpointable dict.

Saved and restored: actor, critic, Adam, the lr schedule, the env (``Go2Env.state_dict``: its
physics, commands, counters, embodiments, generator), the transforms (randomisation and
curriculum state, their generator), the collector's carried tensordict (the observation it
acts on next, with ``RewardSum``'s running episode return), the process RNGs and the
counters. Restoring happens after the collector is built (building it resets the env), so a
resumed run continues exactly where the saved one stood. ``pending_eval``: the metrics of an
iteration that was learnt but not yet evaluated and logged when a signal stopped the run; the
resumed run evaluates and logs it first.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from tensordict import TensorDict
from torchrl.checkpoint import GlobalRNGState

from embodyrl.modules.implicit import load_actor_weights
from embodyrl.modules.loading import load_widening_inputs
from embodyrl.provenance import git_commit, machine_label

if TYPE_CHECKING:
    from embodyrl.training.ppo import PPOTrainer

__all__ = ["RunState"]


class RunState:
    """The counters and provenance of a run, and the (de)serialisation of the trainer."""

    def __init__(self, trainer: PPOTrainer) -> None:
        self.trainer = trainer
        self.counters: dict[str, Any] = {
            "iteration": 0,
            "frames": 0,
            "wall_clock_s": 0.0,
            "resumes": 0,
            "blowup_streak": 0,
        }
        self.init_from = trainer.cfg.init_from  # the run's starting weights, kept across resumes
        self.pending_eval: dict | None = None  # an iteration learnt, not yet evaluated/logged
        self.commits = [git_commit()]  # the code of each training segment (one per resume)
        self.machines = [machine_label()]  # and the machine it ran on (its wall-clock's)

    def state_dict(self) -> dict:
        t = self.trainer
        # torchrl's Collector.state_dict does not hold the tensordict it carries between
        # batches (the next step's input), so it is read from the collector directly.
        carrier = t.collector._carrier
        return {
            "actor": t.actor.state_dict(),
            "critic": t.critic.state_dict(),
            "optimizer": t.optimizer.state_dict(),
            "schedule": t.schedule.state_dict(),
            "transforms": t.env.transform.state_dict(),
            "env": t.env.base_env.state_dict(),
            "carrier": carrier.to_dict(),
            "rng": GlobalRNGState().state_dict(),
            "counters": dict(self.counters),
            "config": t.raw_cfg,
            "run_dir": str(t.run_dir),
            "init_from": self.init_from,
            "commits": list(self.commits),
            "machines": list(self.machines),
            "pending_eval": self.pending_eval,
        }

    def load(self, state: Mapping[str, Any]) -> None:
        """Continue the run ``state`` was saved from (counts one more resume)."""
        t = self.trainer
        self.load_weights(state)
        t.optimizer.load_state_dict(state["optimizer"])
        t.schedule.load_state_dict(state["schedule"])
        t.env.transform.load_state_dict(state["transforms"])
        if "env" in state:
            t.env.base_env.load_state_dict(state["env"])
            carrier = t.collector._carrier
            carrier.update(TensorDict(state["carrier"], batch_size=carrier.batch_size))
        else:
            warnings.warn(
                "this checkpoint predates exact resume (no env state): the envs start new "
                "episodes, so the run goes on but not exactly as it would have",
                stacklevel=3,
            )
        GlobalRNGState().load_state_dict(_global_rng_state(state["rng"]))
        self.counters.update(state["counters"])
        self.counters["resumes"] += 1
        self.init_from = state.get("init_from")
        self.pending_eval = state.get("pending_eval")
        self.commits = [*state.get("commits", []), *self.commits]
        self.machines = [*state.get("machines", []), *self.machines]

    def load_weights(self, state: Mapping[str, Any]) -> None:
        """Actor and critic only (``init_from``: a new run from another run's weights). The
        critic may have gained inputs (e.g. ``env.privileged_heading``): its new input columns
        start at zero weight, so it starts as the loaded critic. An implicit actor takes a URMA
        actor's weights and keeps its own history encoder (:mod:`embodyrl.modules.implicit`)."""
        new = load_actor_weights(self.trainer.actor, state["actor"])
        if new:
            print(f"init_from: actor's history encoder new ({len(new)} entries keep their init)")
        for entry in load_widening_inputs(self.trainer.critic, state["critic"]):
            print(f"init_from: critic {entry} (new inputs start at zero weight)")


def _global_rng_state(rng: Mapping[str, Any]) -> Mapping[str, Any]:
    """``GlobalRNGState`` form of a checkpoint's RNGs (older checkpoints stored ``torch``,
    ``numpy`` as a dict and ``python``)."""
    if "torch_cpu" in rng:
        return rng
    np_state = rng["numpy"]
    numpy = tuple(np_state[k] for k in ("bit_generator", "key", "pos", "has_gauss"))
    version, internal, gauss = rng["python"]
    return {
        "torch_cpu": rng["torch"],
        "numpy": (*numpy, np_state["cached_gaussian"]),
        "python": (version, tuple(internal), gauss),
    }
