"""An interrupted ``recipes/evaluate_locomotion.py`` run continued: ``resume=<its run dir>``
keeps the results of its ``eval_partial.json`` when they were measured under the same
protocol (everything but how the command was typed must match), and measures the rest."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["PARTIAL", "saved_results"]

PARTIAL = "eval_partial.json"
IGNORED = ("command",)  # the same settings may be typed in another order


def _plain(value: Any) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def saved_results(run_dir: str | Path, protocol: Mapping[str, Any]) -> dict[str, dict]:
    """``{condition: {description: summary}}`` saved in ``run_dir``'s partial file.

    Raises:
        FileNotFoundError: ``run_dir`` holds no partial results.
        ValueError: they were measured under another protocol (the message names the key).
    """
    path = Path(run_dir) / PARTIAL
    if not path.is_file():
        raise FileNotFoundError(
            f"resume={str(run_dir)!r}: no {PARTIAL} there (an evaluation's run folder holds one "
            "from its first result on)"
        )
    saved = json.loads(path.read_text())
    theirs = saved.get("protocol") or {}
    for key in sorted((set(protocol) | set(theirs)) - set(IGNORED)):
        if _plain(protocol.get(key)) != _plain(theirs.get(key)):
            raise ValueError(
                f"resume={str(run_dir)!r}: its results were measured with {key}="
                f"{theirs.get(key)!r}, this run has {protocol.get(key)!r}; rerun with the same "
                "settings (and code), or without resume="
            )
    return saved.get("results") or {}
