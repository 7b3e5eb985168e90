"""The training budget an implicit policy's card states against the base policy's.

Both start from the nominal policy: the base policy's budget is the frames of its stages after
the nominal stage (its ``lineage.json``), the implicit policy's the frames of its own run.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.reports.lineage import read_lineage

#: The base policy's first stage, the weights both policies start from.
NOMINAL_STAGE = "nominal"


def frames_after_nominal(lineage_file: str | Path) -> tuple[int, int]:
    """(frames of the stages after the nominal one, frames from scratch) of a lineage.json."""
    stages = read_lineage(lineage_file)["stages"]
    total = sum(s["frames"] for s in stages)
    return total - sum(s["frames"] for s in stages if s.get("stage") == NOMINAL_STAGE), total


def budget_lines(state: Mapping[str, Any], base_lineage: str | Path) -> list[str]:
    """The card's budget line for an implicit policy's checkpoint ``state`` (none for a URMA
    policy, or when the base policy's ``base_lineage`` file is missing)."""
    if not (state.get("config") or {}).get("implicit") or not Path(base_lineage).is_file():
        return []
    after, total = frames_after_nominal(base_lineage)
    frames = state["counters"]["frames"]
    return [
        f"- budget: {frames:,} frames from `{state.get('init_from') or '-'}` "
        f"({frames / after:.2f} of the base policy's {after:,} frames after the same nominal "
        f"stage; {total:,} from scratch), history window "
        f"{state['config']['env']['history_window']} steps"
    ]
