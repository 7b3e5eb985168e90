"""Provenance of a run: the code it ran (git commit), the machine it ran on, and the runs it
started from (lineage)."""

from __future__ import annotations

import json
import os
import platform
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: Folders whose untracked files change what runs (code and configs). An untracked file
#: elsewhere (a new artifact being evaluated, whose weights the results name by hash, or a
#: note) does not make the tree dirty; a changed tracked file anywhere does.
CODE_PATHS = ("embodyrl", "recipes", "configs", "benchmarks", "experiments")


def git_commit() -> str:
    """The current commit hash, with ``-dirty`` when the code that runs differs from it (a
    tracked file changed, or an untracked file in ``CODE_PATHS``), or ``unknown``."""
    try:
        sha = _git("rev-parse", "HEAD")
        changed = _git("status", "--porcelain", "--untracked-files=no")
        untracked_code = _git(
            "ls-files", "--others", "--exclude-standard", "--", *(f":(top){p}" for p in CODE_PATHS)
        )
        return sha + ("-dirty" if changed or untracked_code else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], capture_output=True, text=True, check=True).stdout.strip()


def machine() -> dict[str, Any]:
    """CPU model, core count, the bfloat16 flags and the load average now."""
    model, flags = platform.processor() or "unknown", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
    except OSError:
        pass
    fast_bf16 = sorted(flags & {"amx_bf16", "avx512_bf16"})
    return {"cpu": model, "cores": os.cpu_count(), "avx2": "avx2" in flags,
            "bf16_units": fast_bf16, "load_average": round(os.getloadavg()[0], 2)}  # fmt: skip


def machine_label() -> str:
    """``<CPU model>, <n> cores``: what a run's wall-clock was measured on."""
    m = machine()
    return f"{m['cpu']}, {m['cores']} cores"


LINEAGE_COUNTERS = ("iteration", "frames", "wall_clock_s", "resumes")
#: A lineage entry's ``actor`` for a run of the implicit policy (``config.implicit`` set).
IMPLICIT_ACTOR = "implicit"
#: The chain frozen beside an exported checkpoint (a model card's ``lineage.json``).
LINEAGE_FILE = "lineage.json"


def _frozen_chain(checkpoint: Path, state: Mapping[str, Any]) -> list[dict[str, Any]] | None:
    """The lineage frozen beside ``checkpoint`` at its export, if it is this checkpoint's
    (its first entry has the checkpoint's run name and counters); else None."""
    path = checkpoint.parent / LINEAGE_FILE
    if not path.is_file():
        return None
    chain = json.loads(path.read_text())
    if isinstance(chain, dict):  # {"rebuild", "stages": oldest first} (reports.lineage)
        chain = list(reversed(chain.get("stages", [])))
    entry = lineage_entry(state)
    first = {k: (chain[0] if chain else {}).get(k) for k in entry}
    return chain if first == entry else None


def machines_of(state: Mapping[str, Any]) -> dict[str, list[str]]:
    """``{"machines": [...]}``, the machines a run's segments ran on, oldest first and each
    once (empty for a checkpoint saved before runs recorded them)."""
    machines = list(dict.fromkeys(state.get("machines", [])))
    return {"machines": machines} if machines else {}


def parent_of(state: Mapping[str, Any]) -> str | None:
    """The checkpoint a run started from (``init_from``, saved or in its config), or None."""
    return state.get("init_from") or state.get("config", {}).get("init_from")


def lineage_entry(state: Mapping[str, Any]) -> dict[str, Any]:
    """A checkpoint's lineage entry: its run name and ``LINEAGE_COUNTERS``, and ``actor:
    implicit`` for an implicit policy's run (a URMA run's entry has no ``actor``)."""
    c, cfg = state["counters"], state.get("config", {})
    return {
        "run_name": cfg.get("run_name", "?"),
        **{k: c[k] for k in LINEAGE_COUNTERS},
        **({"actor": IMPLICIT_ACTOR} if cfg.get("implicit") else {}),
    }


def check_lineage_parent(parent: str | os.PathLike | None, key: str = "lineage_parent") -> None:
    """A given parent (where a checkpoint's ``init_from`` lives now) must be a file: a wrong
    path would be frozen into the lineage as a missing ancestor."""
    if parent is not None and not Path(parent).is_file():
        raise FileNotFoundError(f"{key}={str(parent)!r}: no such checkpoint file")


def lineage(
    state: Mapping[str, Any], max_depth: int = 10, parent: str | None = None
) -> list[dict[str, Any]]:
    """This run and the runs it was started from (``init_from``), newest first: each with
    its run name, the checkpoint it started from and its ``LINEAGE_COUNTERS``. A missing
    ancestor ends the chain with an entry whose ``missing`` is True. Ancestors are read with
    the safe loader. ``parent`` replaces the first ``init_from`` path: where the parent file
    has since moved (e.g. a new policy took over its artifact folder), the recorded path no
    longer names it. Model cards freeze the chain at export (``lineage.json``) for this
    reason, and an ancestor with its own frozen chain beside it ends the walk with that chain
    (its recorded ``init_from`` may name a folder another policy has taken over since)."""
    from embodyrl.checkpoint import load_checkpoint

    check_lineage_parent(parent)

    chain: list[dict[str, Any]] = []
    override = parent
    while True:
        chain.append({**lineage_entry(state), **machines_of(state)})
        parent = override or parent_of(state)
        override = None  # only the first hop
        if not parent or len(chain) > max_depth:
            return chain
        chain[-1]["init_from"] = str(parent)
        if not Path(parent).is_file():
            chain.append({"run_name": str(parent), "missing": True})
            return chain
        state = load_checkpoint(parent)
        frozen = _frozen_chain(Path(parent), state)
        if frozen is not None:
            return chain + frozen
