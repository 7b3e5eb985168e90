"""Convergence time of an estimate after an abrupt change.

Per env, with the change first run at step index ``k`` (the policy's estimate at step ``i``
is made at ``i * dt``): the estimate has *settled* at the first step ``i > k`` from which
``|estimate - truth_after| <= tolerance * |truth_after - truth_before|`` holds at every step
until the episode ends (its failing step, else the last step rolled out). The convergence
time is ``(i - k) * dt``; an env that never settles counts as infinite; an env that failed
before the change has no time (NaN) and is left out. Summaries use nearest-rank percentiles
(so infinite times stay infinite instead of turning into NaN).

The paper's figure shows the estimate averaged over trials; :func:`mean_trace_settling` applies
the same rule to that mean trace. It is the kinder reading (per-env noise averages out) and is
reported beside the per-env times, never instead of them.
"""

from __future__ import annotations

import math
from typing import Any

import torch

TOLERANCE = 0.2


def convergence_times(
    estimate: torch.Tensor,
    truth_before: torch.Tensor,
    truth_after: torch.Tensor,
    index: int,
    dt: float,
    end: torch.Tensor | None = None,
    tolerance: float = TOLERANCE,
) -> torch.Tensor:
    """Seconds [N] from the change to settling (see the module docstring); ``estimate`` is
    [N, T], ``truth_*`` [N], ``end`` [N] the first step not in the episode (default T)."""
    n, t = estimate.shape
    if not 0 <= index < t - 1:
        raise ValueError(f"change index {index} must lie in [0, {t - 1}) for {t} steps")
    end = torch.full((n,), t) if end is None else end.clamp(max=t)
    band = tolerance * (truth_after - truth_before).abs()
    inside = (estimate - truth_after.unsqueeze(1)).abs() <= band.unsqueeze(1)
    steps = torch.arange(t).expand(n, t)
    in_episode = steps < end.unsqueeze(1)
    outside = ~inside & in_episode & (steps > index)
    # the last step outside the band after the change (index itself where there is none)
    last_out = torch.where(outside, steps, torch.full_like(steps, index)).amax(1)
    settle = last_out + 1
    times = (settle - index).double() * dt
    never = settle >= end  # outside the band until the episode ended
    times = torch.where(never, torch.full_like(times, math.inf), times)
    return torch.where(end <= index, torch.full_like(times, math.nan), times)


def mean_trace_settling(
    estimate_mean: list[float], truth_mean: list[float], dt: float, tolerance: float = TOLERANCE
) -> float:
    """Seconds from the change to settling of the trials' mean estimate against their mean
    truth (the rule of :func:`convergence_times`); the change is the truth's largest step."""
    est, truth = torch.tensor([estimate_mean]), torch.tensor(truth_mean)
    if est.shape[1] != truth.shape[0] or truth.shape[0] < 2:
        raise ValueError(
            f"mean traces must be equally long and >= 2 steps: {est.shape[1]} and {truth.shape[0]}"
        )
    index = int((truth[1:] - truth[:-1]).abs().argmax())
    if index >= truth.shape[0] - 2:
        raise ValueError(f"the truth changes at its last steps ({index}): nothing to settle")
    times = convergence_times(est, truth[index : index + 1], truth[index + 1 : index + 2],
                              index, dt, tolerance=tolerance)  # fmt: skip
    return float(times[0])


def nearest_rank(values: list[float], q: float) -> float:
    """The nearest-rank ``q``-th percentile (0 < q <= 100) of ``values``."""
    ordered = sorted(values)
    return ordered[max(0, math.ceil(q / 100 * len(ordered)) - 1)]


def summarize_convergence(times: torch.Tensor) -> dict[str, Any]:
    """``{envs, never_settled, median_s, p90_s}`` over the envs alive at the change."""
    values = [v for v in times.tolist() if not math.isnan(v)]
    if not values:
        return {"envs": 0, "never_settled": 0, "median_s": None, "p90_s": None}
    return {
        "envs": len(values),
        "never_settled": sum(math.isinf(v) for v in values),
        "median_s": nearest_rank(values, 50),
        "p90_s": nearest_rank(values, 90),
    }


__all__ = [
    "TOLERANCE",
    "convergence_times",
    "mean_trace_settling",
    "nearest_rank",
    "summarize_convergence",
]
