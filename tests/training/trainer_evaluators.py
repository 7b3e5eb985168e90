"""Evaluators for the trainer tests (the evaluator protocol of ``PPOTrainer``).

``periodic_evaluator`` is the recipe's ``embodyrl.eval.periodic.PeriodicEvaluator`` when it
exists, else a tiny local stand-in with the same call: a deterministic rollout every
``eval.every`` iterations, mean return as ``eval/return``.
"""

from __future__ import annotations

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from embodyrl.tasks.factory import make_env


class LocalPeriodicEvaluator:
    def __init__(self, eval_cfg, env_cfg, seed: int) -> None:
        self.every, self.steps = int(eval_cfg["every"]), int(eval_cfg["steps"])
        self.env = make_env(int(eval_cfg["num_envs"]), seed + 10_000, env_cfg)

    def __call__(self, policy, iteration: int):
        if not self.every or iteration % self.every:
            return {}, {}
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            traj = self.env.rollout(self.steps, policy, break_when_any_done=False)
        return {"eval/return": traj["next", "reward"].sum(-2).mean().item()}, {}


def periodic_evaluator(eval_cfg, env_cfg, seed: int):
    try:
        from embodyrl.eval.periodic import PeriodicEvaluator
    except ImportError:
        return LocalPeriodicEvaluator(eval_cfg, env_cfg, seed)
    return PeriodicEvaluator(eval_cfg, env_cfg, seed)


class RecordingEvaluator:
    """Returns ``eval/iteration`` every call and a video at ``video_at``; remembers calls."""

    def __init__(self, video_at: int | None = None, interrupt_at: int | None = None) -> None:
        self.calls: list[tuple[object, int]] = []
        self.video_at, self.interrupt_at = video_at, interrupt_at

    def __call__(self, policy, iteration: int):
        self.calls.append((policy, iteration))
        if iteration == self.interrupt_at:
            raise KeyboardInterrupt
        videos = {}
        if iteration == self.video_at:
            videos["eval/video"] = (torch.zeros(3, 8, 8, 3, dtype=torch.uint8).numpy(), 10)
        return {"eval/iteration": float(iteration)}, videos
