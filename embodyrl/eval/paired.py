"""Paired comparison of two models on the same trials, corrected for the points compared.

Every model of an experiment runs on the same seeded trials (starts, nuisance draws, noise),
so trial ``i`` of one model and trial ``i`` of another differ only in the model. The paired
difference ``d_i = R_model,i - R_baseline,i`` removes the trials' shared spread; its mean gets
a normal-approximation interval at the Bonferroni level ``1 - (1 - level) / comparisons``
(two-sided), so "below at some point" holds at ``level`` over all points together.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from statistics import NormalDist
from typing import Any

ABOVE, BELOW, NO_DIFFERENCE = "above", "below", "no difference"


def paired_difference(
    model: Sequence[float], baseline: Sequence[float], comparisons: int = 1, level: float = 0.95
) -> dict[str, Any]:
    """``{mean, low, high, trials, verdict}`` of ``model - baseline`` trial by trial."""
    if len(model) != len(baseline) or len(model) < 2:
        raise ValueError(
            f"paired trials must be equal in number and at least 2: got {len(model)} and "
            f"{len(baseline)}"
        )
    if comparisons < 1 or not 0 < level < 1:
        raise ValueError(f"comparisons={comparisons} (>= 1) and level={level} (in (0, 1))")
    d = [a - b for a, b in zip(model, baseline, strict=True)]
    n = len(d)
    mean = sum(d) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1))
    z = NormalDist().inv_cdf(1 - (1 - level) / (2 * comparisons))
    half = z * sd / math.sqrt(n)
    low, high = mean - half, mean + half
    verdict = BELOW if high < 0 else ABOVE if low > 0 else NO_DIFFERENCE
    return {"mean": mean, "low": low, "high": high, "trials": n, "verdict": verdict}


def paired_against(
    results: Mapping[str, Mapping[str, Any]],
    model: str,
    baseline: str = "no_adaptation",
    level: float = 0.95,
) -> dict[str, dict[str, Any]]:
    """``{condition: paired_difference}`` of ``model`` against ``baseline`` at every condition
    where both kept their per-trial returns, Bonferroni-corrected over those conditions."""
    points = {
        cond: (rows[model]["trial_returns"], rows[baseline]["trial_returns"])
        for cond, rows in results.items()
        if "trial_returns" in rows.get(model, {}) and "trial_returns" in rows.get(baseline, {})
    }
    return {c: paired_difference(a, b, len(points), level) for c, (a, b) in points.items()}


__all__ = ["ABOVE", "BELOW", "NO_DIFFERENCE", "paired_against", "paired_difference"]
