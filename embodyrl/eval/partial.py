"""Partial results that a rerun continues from, kept only when they were measured under the
same protocol (everything but how the command was typed must match): ``recipes/
evaluate_locomotion.py resume=<its run dir>`` and the identifiability probe's rows."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["PARTIAL", "saved_results", "saved_under"]

PARTIAL = "eval_partial.json"
IGNORED = ("command",)  # the same settings may be typed in another order


def _plain(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def saved_under(path: str | Path, protocol: Mapping[str, Any], field: str, remedy: str):
    """``path``'s ``field`` when its ``"protocol"`` equals ``protocol``; None when there is
    no such file.

    Raises:
        ValueError: it was measured under another protocol (the message names the key and
            ends with ``remedy``).
    """
    path = Path(path)
    if not path.is_file():
        return None
    saved = json.loads(path.read_text())
    theirs = saved.get("protocol") or {}
    for key in sorted((set(protocol) | set(theirs)) - set(IGNORED)):
        if _plain(protocol.get(key)) != _plain(theirs.get(key)):
            raise ValueError(
                f"{path}: its results were measured with {key}={theirs.get(key)!r}, this run "
                f"has {protocol.get(key)!r}; rerun with the same settings (and code), or {remedy}"
            )
    return saved.get(field) or {}


def saved_results(run_dir: str | Path, protocol: Mapping[str, Any]) -> dict[str, dict]:
    """``{condition: {description: summary}}`` of the evaluation run folder ``run_dir``.

    Raises:
        FileNotFoundError: ``run_dir`` holds no partial results.
        ValueError: they were measured under another protocol (the message names the key).
    """
    saved = saved_under(Path(run_dir) / PARTIAL, protocol, "results", "without resume=")
    if saved is None:
        raise FileNotFoundError(
            f"resume={str(run_dir)!r}: no {PARTIAL} there (an evaluation's run folder holds one "
            "from its first result on)"
        )
    return saved
