"""What a finished PPO run prints: why it stopped, where its policy is and what to run next."""

from __future__ import annotations

from pathlib import Path

__all__ = ["finish_message"]


def _when(at: dict) -> str:
    return (
        f"iteration {at['iteration']}, {at['frames']:,} frames, "
        f"{at['wall_clock_s'] / 60:.1f} min of training"
    )


def finish_message(
    checkpoint: str | Path,
    reason: str | None,
    counters: dict,
    criteria: str | None = None,
    stop_at_criteria: bool = False,
) -> str:
    """Lines for the end of ``recipes/ppo_urma.py``: ``reason`` is the trainer's
    :meth:`~embodyrl.training.ppo.PPOTrainer.stop_reason` (``None``: stopped early, e.g. by a
    signal), ``criteria`` the run's ``eval.criteria`` (a condition set's name)."""
    ckpt = str(checkpoint)
    met = counters.get("criteria_met")
    now = _when(counters)
    if reason == "criteria":
        head = f"Done: the policy met the {criteria} criteria at {_when(met)}."
    elif reason == "time":
        head = f"Stopped at the time cap (max_minutes) after {now}."
    elif reason == "frames":
        head = f"Stopped at total_frames after {now}."
    else:
        head = f"Stopped before any limit, after {now}."
    if criteria and reason != "criteria":
        head += (
            f" The {criteria} criteria were first met at {_when(met)}."
            if met
            else f" The {criteria} criteria were not met yet."
        )
    go_on = "total_frames=<more frames>" if reason == "frames" else "max_minutes=<more minutes>"
    if reason == "criteria" or (stop_at_criteria and met):
        go_on += " stop_at_criteria=false"
    lines = [
        head,
        f"  policy:      {ckpt}",
        f"  watch it:    python recipes/play.py policy={ckpt} condition=nominal_forward",
        f"  evaluate it: python recipes/evaluate_locomotion.py checkpoint={ckpt} "
        f"{_evaluate_args(criteria)}   # the honest evaluation, 100 trials",
        f"  go on:       python recipes/ppo_urma.py resume={ckpt} {go_on}",
        f"  base policy: python recipes/ppo_urma.py preset=embodiment init_from={ckpt}   "
        "# then preset=base (docs/base_policy.md)",
    ]
    return "\n".join(lines)


def _evaluate_args(criteria: str | None) -> str:
    """The evaluator's conditions and criteria for a run whose ``eval.criteria`` is ``criteria``."""
    if not criteria:
        return "eval_conditions=[nominal_commands]"
    return f"eval_conditions=[{criteria}] criteria={criteria}"
