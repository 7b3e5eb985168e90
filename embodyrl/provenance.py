"""Provenance of a run: the code it ran (git commit) and the runs it started from (lineage)."""

from __future__ import annotations

import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def git_commit() -> str:
    """The current commit hash (with ``-dirty`` when the tree has changes), or ``unknown``."""
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True)
        return sha + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


LINEAGE_COUNTERS = ("iteration", "frames", "wall_clock_s", "resumes")


def lineage(
    state: Mapping[str, Any], max_depth: int = 10, parent: str | None = None
) -> list[dict[str, Any]]:
    """This run and the runs it was started from (``init_from``), newest first: each with
    its run name, the checkpoint it started from and its ``LINEAGE_COUNTERS``. A missing
    ancestor ends the chain with an entry whose ``missing`` is True. Ancestors are read with
    the safe loader. ``parent`` replaces the first ``init_from`` path: where the parent file
    has since moved (e.g. a new policy took over its artifact folder), the recorded path no
    longer names it. Model cards freeze the chain at export (``lineage.json``) for this
    reason."""
    from embodyrl.checkpoint import load_checkpoint

    chain: list[dict[str, Any]] = []
    override = parent
    while True:
        cfg, c = state.get("config", {}), state["counters"]
        chain.append({"run_name": cfg.get("run_name", "?"), **{k: c[k] for k in LINEAGE_COUNTERS}})
        parent = override or state.get("init_from") or cfg.get("init_from")
        override = None  # only the first hop
        if not parent or len(chain) > max_depth:
            return chain
        chain[-1]["init_from"] = str(parent)
        if not Path(parent).is_file():
            chain.append({"run_name": str(parent), "missing": True})
            return chain
        state = load_checkpoint(parent)
