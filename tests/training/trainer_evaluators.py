"""A recording evaluator for the trainer tests (the evaluator protocol of ``PPOTrainer``)."""

from __future__ import annotations

import torch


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
