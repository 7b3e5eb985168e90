"""Learning-rate schedules for PPO: adaptive on the KL divergence, linear decay, constant."""

from __future__ import annotations

import torch

SCHEDULES = ("adaptive", "linear", "constant")


class LearningRateSchedule:
    """Sets the optimiser's learning rate after each minibatch (adaptive) or iteration (linear).

    ``adaptive`` (as in rsl_rl): divide the rate by 1.5 when the policy's KL divergence per
    update exceeds twice ``target_kl``, multiply it by 1.5 when it falls below half of it,
    within [min_lr, max_lr]. ``linear``: decay from ``lr`` to ``min_lr`` over the run.
    """

    def __init__(
        self,
        optimizer: torch.optim.Optimizer,
        kind: str,
        lr: float,
        target_kl: float = 0.01,
        min_lr: float = 1e-5,
        max_lr: float = 1e-2,
    ) -> None:
        if kind not in SCHEDULES:
            raise ValueError(f"unknown lr schedule {kind!r}; choose one of {SCHEDULES}")
        if not 0 < min_lr <= lr <= max_lr:
            raise ValueError(f"need 0 < min_lr <= lr <= max_lr, got {min_lr}, {lr}, {max_lr}")
        self.optimizer, self.kind, self.base_lr = optimizer, kind, lr
        self.target_kl, self.min_lr, self.max_lr = target_kl, min_lr, max_lr
        self.lr = lr
        self._apply()

    def _apply(self) -> None:
        for group in self.optimizer.param_groups:
            group["lr"] = self.lr

    def after_minibatch(self, kl: float) -> None:
        if self.kind != "adaptive":
            return
        if kl > 2.0 * self.target_kl:
            self.lr = max(self.min_lr, self.lr / 1.5)
        elif 0.0 <= kl < 0.5 * self.target_kl:
            self.lr = min(self.max_lr, self.lr * 1.5)
        self._apply()

    def after_iteration(self, progress: float) -> None:
        """``progress`` in [0, 1]: fraction of the run done."""
        if self.kind == "linear":
            p = min(max(progress, 0.0), 1.0)
            self.lr = self.base_lr + p * (self.min_lr - self.base_lr)
            self._apply()

    def state_dict(self) -> dict:
        return {"lr": self.lr}

    def load_state_dict(self, state: dict) -> None:
        self.lr = float(state["lr"])
        self._apply()
