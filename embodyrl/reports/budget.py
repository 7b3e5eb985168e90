"""The training budget an implicit policy's card states against the base policy's.

Both start from the nominal policy: the base policy's budget is the frames of its stages after
the nominal stage (its ``lineage.json``), the implicit policy's the frames of its own run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import takewhile
from pathlib import Path
from typing import Any

from embodyrl.provenance import IMPLICIT_ACTOR
from embodyrl.reports.lineage import read_lineage

#: The base policy's first stage, the weights both policies start from.
NOMINAL_STAGE = "nominal"


def frames_after_nominal(lineage_file: str | Path) -> tuple[int, int]:
    """(frames of the stages after the nominal one, frames from scratch) of a lineage.json."""
    stages = read_lineage(lineage_file)["stages"]
    total = sum(s["frames"] for s in stages)
    return total - sum(s["frames"] for s in stages if s.get("stage") == NOMINAL_STAGE), total


def budget_lines(
    state: Mapping[str, Any],
    base_lineage: str | Path,
    chain: Sequence[Mapping[str, Any]] = (),
) -> list[str]:
    """The card's budget line for an implicit policy's checkpoint ``state`` (none for a URMA
    policy, or when the base policy's ``base_lineage`` file is missing). ``chain``: the card's
    lineage, newest first; its leading implicit stages (a pipeline's) are counted together,
    and without it the checkpoint's own run is the budget."""
    if not (state.get("config") or {}).get("implicit") or not Path(base_lineage).is_file():
        return []
    after, total = frames_after_nominal(base_lineage)
    own = list(takewhile(lambda e: e.get("actor") == IMPLICIT_ACTOR, chain)) or [
        {"frames": state["counters"]["frames"], "init_from": state.get("init_from")}
    ]
    frames = sum(e["frames"] for e in own)
    stages = f" in {len(own)} stages" if len(own) > 1 else ""
    return [
        f"- budget: {frames:,} frames{stages} from `{own[-1].get('init_from') or '-'}` "
        f"({frames / after:.2f} of the base policy's {after:,} frames after the same nominal "
        f"stage; {total:,} from scratch), history window "
        f"{state['config']['env']['history_window']} steps"
    ]
