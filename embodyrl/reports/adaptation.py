"""Oracle, adapters and No Adaptation on the same trials, and the share of the Oracle - No
Adaptation gap in return that each adapter closes.

Inputs are ``eval.json`` files of ``recipes/evaluate_locomotion.py``: one *base* evaluation
holding the ``true`` and ``nominal`` (No Adaptation) rows, optionally an *oracle* evaluation
holding the ``adaptable`` row (``descriptions=[adaptable]``), and one evaluation per
adapter label holding its ``adaptive`` row (``adapter=<checkpoint> descriptions=[]``), or, for
the ceiling an explicit adapter can reach, an ``adaptable`` row (``descriptions=[adaptable]``:
the truth in the adapter's columns, canonical PD gains) compared like an adapter. They are
combined only when they ran the same trials: the same policy checkpoint (md5), seed, trials,
evaluation band, failure rule, episode length and condition configs; anything else is a
``ValueError`` naming the field and both values.

The Oracle is the base policy told the truth in the adapters' columns and the canonical values
elsewhere (the ``adaptable`` row of the oracle evaluation); the base policy told every true value
(``true``) is then a reference row, "Oracle (all)". Without an oracle evaluation the ``true`` row
is the Oracle (``oracle: "true"`` in the output).

Per condition and adapter, the share of the gap closed is

    S = (R_adapter - R_NA) / (R_Oracle - R_NA)

and is defined only where the Oracle's return interval lies above No Adaptation's: where the
two 95 % intervals overlap there is no gap beyond noise to close ("no gap"), and where the
Oracle's lies below No Adaptation's the description does not help ("oracle below"); the raw
returns are reported instead and the condition is left out of the mean. The hard conditions
are all but the intact robot's (``nominal`` and ``nominal_*``).

Targets per adapter: mean S over the hard conditions with a gap >= 0.8, each S capped at 1
for the verdict (beating the Oracle on one body does not make up for a shortfall on another;
the uncapped mean is reported beside it); survival >= 0.8 on
``fr_leg_0.3`` and ``payload_5kg``; and never below No Adaptation beyond its interval (the
adapter's return interval entirely below No Adaptation's is a violation, in any condition).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.eval.descriptions import ADAPTABLE, ADAPTIVE, LABELS, NOMINAL, TRUE
from embodyrl.eval.srel import GAP, NO_GAP, ORACLE_BELOW, gap_status, share_closed
from embodyrl.io import file_md5

MEAN_SHARE_TARGET = 0.8
SURVIVAL_TARGET = 0.8
SURVIVAL_CONDITIONS = ("fr_leg_0.3", "payload_5kg")

#: Protocol fields that must agree (the same trials); ``episode_s`` where both record it.
#: ``checkpoint_md5`` agrees when the two name the same weights: the same file, or one the
#: inference conversion of the other (``policy_md5s``, :func:`same_policy`).
SAME_TRIALS = ("checkpoint_md5", "seed", "trials", "band", "failure")


def policy_md5s(protocol: Mapping[str, Any]) -> set[str]:
    """Every md5 naming the evaluated policy's weights: ``policy_md5s`` where recorded (the
    file's and its training checkpoint's), else the file's ``checkpoint_md5``."""
    return set(protocol.get("policy_md5s") or [protocol.get("checkpoint_md5")]) - {None}


def same_policy(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Whether protocols ``a`` and ``b`` evaluated the same policy weights."""
    return bool(policy_md5s(a) & policy_md5s(b))


#: The metrics of each row kept in ``adaptation.json`` (those present in the input).
ROW_METRICS = (
    "trials",
    "survival",
    "survival_ci_low",
    "survival_ci_high",
    "return",
    "return_ci_low",
    "return_ci_high",
    "distance_m",
    "distance_m_ci_low",
    "distance_m_ci_high",
    "commanded_distance_m",
    "heading_deviation_rad",
    "heading_deviation_rad_ci_low",
    "heading_deviation_rad_ci_high",
    "fell",
    "overspeed",
    "progress_speed",
    "trunk_mass_abs_error_kg",
    "estimate_rmse",
)


#: The row an adapter label's evaluation supplies, in order of preference.
ADAPTER_ROWS = (ADAPTIVE, ADAPTABLE)


def adapter_row(ev: Mapping[str, Any], condition: str) -> Mapping[str, Any] | None:
    """The ``adaptive`` (else ``adaptable``) row of ``condition`` in evaluation ``ev``."""
    rows = ev["results"].get(condition, {})
    return next((rows[k] for k in ADAPTER_ROWS if k in rows), None)


def is_hard(condition: str) -> bool:
    """Every condition but the intact robot's (``nominal``, ``nominal_forward``, ...)."""
    return condition != "nominal" and not condition.startswith("nominal_")


def label_of(key: str, oracle: str = TRUE) -> str:
    """The row's name: ``oracle`` (the key of the row S uses) -> Oracle, ``true`` beside an
    ``adaptable`` Oracle -> Oracle (all), ``nominal`` -> No Adaptation, ``explicit`` ->
    Explicit."""
    if key == oracle:
        return "Oracle"
    if key == TRUE:
        return "Oracle (all)"
    return LABELS[NOMINAL] if key == NOMINAL else key.capitalize()


def _file_info(path: str | Path) -> dict[str, str]:
    return {"path": str(path), "md5": file_md5(path)}


def _check_same_trials(label: str, base: Mapping[str, Any], other: Mapping[str, Any]) -> None:
    """Refuse ``other`` (adapter ``label``'s protocol) unless it ran the base's trials."""
    fields = [
        *SAME_TRIALS,
        *(["episode_s"] if "episode_s" in base and "episode_s" in other else []),
    ]
    for field in fields:
        if field not in base:
            raise ValueError(f"the base evaluation's protocol has no {field!r}: cannot check it")
        differs = (
            not same_policy(base, other)
            if field == "checkpoint_md5"
            else other.get(field) != base[field]
        )
        if differs:
            raise ValueError(
                f"{label} evaluation: protocol.{field} is {other.get(field)!r}, the base "
                f"evaluation's is {base[field]!r}: not the same trials"
            )
    for cond in set(base.get("conditions", {})) & set(other.get("conditions", {})):
        if other["conditions"][cond] != base["conditions"][cond]:
            raise ValueError(
                f"{label} evaluation: protocol.conditions.{cond} is "
                f"{other['conditions'][cond]!r}, the base evaluation's is "
                f"{base['conditions'][cond]!r}: not the same trials"
            )


def _interval(s: Mapping[str, Any], key: str = "return") -> tuple[float, float]:
    return s[f"{key}_ci_low"], s[f"{key}_ci_high"]


def _condition(
    rows: dict[str, dict[str, Any]], adapters: list[str], oracle_key: str
) -> dict[str, Any]:
    oracle, na = rows[oracle_key], rows[NOMINAL]
    status = gap_status(oracle, na)
    shares = {
        a: share_closed(rows[a]["return"], oracle["return"], na["return"])
        if status == GAP
        else None
        for a in adapters
    }
    below = {a: _interval(rows[a])[1] < _interval(na)[0] for a in adapters}
    return {
        "rows": rows,
        "gap": {
            "status": status,
            "oracle_return": oracle["return"],
            "no_adaptation_return": na["return"],
        },
        "share_closed": shares,
        "below_no_adaptation": below,
    }


def _targets(label: str, conditions: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    hard = [c for c, e in conditions.items() if is_hard(c) and e["share_closed"][label] is not None]
    shares = [conditions[c]["share_closed"][label] for c in hard]
    mean = sum(min(x, 1.0) for x in shares) / len(hard) if hard else None
    uncapped = sum(shares) / len(hard) if hard else None
    survival = {}
    for cond in SURVIVAL_CONDITIONS:
        row = conditions[cond]["rows"][label] if cond in conditions else {}
        value = row.get("survival")
        survival[cond] = {"value": value, "passed": value is not None and value >= SURVIVAL_TARGET,
                          **{k: row[k] for k in ("survival_ci_low", "survival_ci_high", "trials")
                             if k in row}}  # fmt: skip
    violations = [
        {
            "condition": c,
            "return": e["rows"][label]["return"],
            "return_ci_high": e["rows"][label]["return_ci_high"],
            "no_adaptation_return": e["rows"][NOMINAL]["return"],
            "no_adaptation_return_ci_low": e["rows"][NOMINAL]["return_ci_low"],
        }
        for c, e in conditions.items()
        if e["below_no_adaptation"][label]
    ]
    return {
        "mean_share_closed": {
            "value": mean,  # each share capped at 1
            "uncapped": uncapped,
            "threshold": MEAN_SHARE_TARGET,
            "conditions": hard,
            "passed": mean is not None and mean >= MEAN_SHARE_TARGET,
        },
        "survival": {
            "threshold": SURVIVAL_TARGET,
            "conditions": survival,
            "passed": all(v["passed"] for v in survival.values()),
        },
        "never_below_no_adaptation": {"violations": violations, "passed": not violations},
    }


def combine(
    base_eval: Mapping[str, Any],
    adapter_evals: Mapping[str, Mapping[str, Any]],
    paths: Mapping[str, str | Path] | None = None,
    oracle_eval: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The comparison (JSON-able) of the Oracle (``oracle_eval``'s ``adaptable`` row, else the
    base evaluation's ``true`` row) and the base evaluation's No Adaptation row with each
    adapter evaluation's adaptive row, for every condition present in all of them (see the
    module docstring). ``paths`` (``{"base": ..., "oracle": ..., <label>: ...}``) names the
    input files, recorded with their md5 in the protocol block."""
    if not adapter_evals:
        raise ValueError("no adapter evaluation to compare (give at least one label=eval.json)")
    clash = sorted(set(adapter_evals) & {TRUE, NOMINAL, *ADAPTER_ROWS, "base", "oracle"})
    if clash:
        raise ValueError(f"adapter labels {clash} are reserved; use e.g. explicit, latent")
    base_protocol = base_eval.get("protocol") or {}
    adapters = list(adapter_evals)
    for label, ev in {**adapter_evals, **({"oracle": oracle_eval} if oracle_eval else {})}.items():
        _check_same_trials(label, base_protocol, ev.get("protocol") or {})
    oracle_key = TRUE if oracle_eval is None else ADAPTABLE
    base_results = base_eval["results"]
    common, dropped = {}, []
    for cond, by_desc in base_results.items():
        present = TRUE in by_desc and NOMINAL in by_desc
        rows = {a: adapter_row(ev, cond) for a, ev in adapter_evals.items()}
        oracle = (oracle_eval or {}).get("results", {}).get(cond, {}).get(ADAPTABLE)
        missing_oracle = oracle_eval is not None and oracle is None
        if not present or missing_oracle or any(row is None for row in rows.values()):
            dropped.append(cond)
            continue
        sources = {**({ADAPTABLE: oracle} if oracle_eval else {}), TRUE: by_desc[TRUE], **rows}
        sources[NOMINAL] = by_desc[NOMINAL]
        common[cond] = {k: {m: s[m] for m in ROW_METRICS if m in s} for k, s in sources.items()}
    if not common:
        raise ValueError(
            "no condition has the Oracle and No Adaptation rows in the base evaluation and an "
            "adaptive (or adaptable) row in every adapter evaluation"
        )
    conditions = {cond: _condition(rows, adapters, oracle_key) for cond, rows in common.items()}
    paths = paths or {}

    def source(key: str, ev: Mapping[str, Any]) -> dict[str, Any]:
        p = ev.get("protocol") or {}
        info = _file_info(paths[key]) if key in paths else {}
        info.update({k: p.get(k) for k in ("commit", "command", "checkpoint", "checkpoint_md5")})
        if "adapter" in p:
            adapter = p["adapter"]
            info["adapter"] = {
                k: adapter.get(k) for k in ("checkpoint", "checkpoint_md5", "config")
            }
        return info

    protocol = {
        "base": source("base", base_eval),
        "adapters": {a: source(a, ev) for a, ev in adapter_evals.items()},
        **({"oracle": source("oracle", oracle_eval)} if oracle_eval else {}),
        **{k: base_protocol.get(k) for k in (*SAME_TRIALS, "episode_s")},
        "hard_conditions": [c for c in conditions if is_hard(c)],
        "dropped_conditions": dropped,
        "targets": {
            "mean_share_closed": f">= {MEAN_SHARE_TARGET} over the hard conditions with a gap",
            "survival": f">= {SURVIVAL_TARGET} on {', '.join(SURVIVAL_CONDITIONS)}",
            "never_below_no_adaptation": "return CI high >= No Adaptation's return CI low",
        },
    }
    return {
        "protocol": protocol,
        "oracle": oracle_key,
        "adapters": adapters,
        "conditions": conditions,
        "targets": {a: _targets(a, conditions) for a in adapters},
    }


__all__ = [
    "GAP",
    "MEAN_SHARE_TARGET",
    "NO_GAP",
    "ORACLE_BELOW",
    "SURVIVAL_CONDITIONS",
    "SURVIVAL_TARGET",
    "combine",
    "gap_status",
    "is_hard",
    "label_of",
    "share_closed",
]
