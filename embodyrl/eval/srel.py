"""S_rel, the share of the Oracle - No Adaptation gap in return a model closes, per point.

    S_rel = (R_model - R_NA) / (R_Oracle - R_NA)

(0 at No Adaptation, 1 at the Oracle). It is defined only where the Oracle's 95 % return
interval lies above No Adaptation's (``gap``); where the two overlap there is no gap beyond
noise (``no gap``) and where the Oracle's lies below the description does not help
(``oracle below``): S_rel is None there and the point leaves the means. S above 1 is kept as
measured, with the return beside it; :func:`srel_means` gives the mean capped at 1 per point
(beating the Oracle on one body does not make up for a shortfall on another) and uncapped.
Rows are evaluation summaries (:func:`~embodyrl.eval.metrics.summarize`): ``return`` and its
``return_ci_low`` / ``return_ci_high``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

GAP, NO_GAP, ORACLE_BELOW = "gap", "no gap", "oracle below"


def _interval(s: Mapping[str, Any], key: str = "return") -> tuple[float, float]:
    return s[f"{key}_ci_low"], s[f"{key}_ci_high"]


def gap_status(oracle: Mapping[str, Any], no_adaptation: Mapping[str, Any]) -> str:
    """``gap`` where the Oracle's return interval lies above No Adaptation's, ``oracle below``
    where it lies below, ``no gap`` where they overlap."""
    (o_low, o_high), (n_low, n_high) = _interval(oracle), _interval(no_adaptation)
    if o_low > n_high:
        return GAP
    return ORACLE_BELOW if o_high < n_low else NO_GAP


def share_closed(r_adapter: float, r_oracle: float, r_no_adaptation: float) -> float:
    """S = (R_adapter - R_NA) / (R_Oracle - R_NA): 0 at No Adaptation, 1 at the Oracle."""
    return (r_adapter - r_no_adaptation) / (r_oracle - r_no_adaptation)


def srel_point(
    model: Mapping[str, Any], oracle: Mapping[str, Any], no_adaptation: Mapping[str, Any]
) -> dict[str, Any]:
    """``{status, s_rel (None unless gap), return, oracle_return, no_adaptation_return}``."""
    status = gap_status(oracle, no_adaptation)  # a gap first: with none the share is undefined
    s = (
        share_closed(model["return"], oracle["return"], no_adaptation["return"])
        if status == GAP
        else None
    )
    return {
        "status": status,
        "s_rel": s,
        "return": model["return"],
        "oracle_return": oracle["return"],
        "no_adaptation_return": no_adaptation["return"],
    }


def srel_means(points: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Mean S_rel over the points with a gap: ``capped`` (each at most 1), ``uncapped``, and
    how many points had a gap out of all (None means where none had)."""
    values = [p["s_rel"] for p in points if p["s_rel"] is not None]
    n = len(values)
    return {
        "capped": sum(min(v, 1.0) for v in values) / n if n else None,
        "uncapped": sum(values) / n if n else None,
        "points_with_gap": n,
        "points": len(points),
    }


__all__ = [
    "GAP",
    "NO_GAP",
    "ORACLE_BELOW",
    "gap_status",
    "share_closed",
    "srel_means",
    "srel_point",
]
