"""Regenerate the generated sections of a markdown document (docs/results.md) and the model
cards from the artifacts' ``eval.json`` files.

A generated section sits between ``<!-- BEGIN GENERATED: <artifact> -->`` and
``<!-- END GENERATED: <artifact> -->``; everything outside the markers is left as written.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable
from pathlib import Path

from embodyrl.io import atomic_write
from embodyrl.reports.model_card import evaluation_lines, render_card

_SECTION = re.compile(
    r"(<!-- BEGIN GENERATED: (?P<name>[\w.\-]+) -->\n).*?(<!-- END GENERATED: (?P=name) -->)",
    re.DOTALL,
)


def artifact_section(artifact: str | Path) -> str:
    """The evaluation section of one artifact folder, from its ``eval.json``."""
    evaluation = json.loads((Path(artifact) / "eval.json").read_text())
    return "\n".join(evaluation_lines(evaluation)) + "\n"


def update_document(doc: str | Path, artifacts: Iterable[str | Path]) -> list[str]:
    """Replace each ``GENERATED: <name>`` section of ``doc`` with the section of the artifact
    folder called ``<name>``. Returns the names replaced; a marker without an artifact (or an
    artifact without a marker) is a ``ValueError`` naming it."""
    doc = Path(doc)
    text = doc.read_text()
    by_name = {Path(a).name: Path(a) for a in artifacts}
    found = [m.group("name") for m in _SECTION.finditer(text)]
    missing = sorted(set(found) - set(by_name))
    if missing:
        raise ValueError(
            f"{doc} has generated sections {missing} with no artifact among {sorted(by_name)}"
        )
    unmarked = sorted(set(by_name) - set(found))
    if unmarked:
        raise ValueError(
            f"{doc} has no '<!-- BEGIN GENERATED: name -->' section for artifacts {unmarked}"
        )
    new = _SECTION.sub(
        lambda m: m.group(1) + artifact_section(by_name[m.group("name")]) + m.group(3), text
    )
    atomic_write(doc, new)
    return found


def render_all(artifacts: Iterable[str | Path], doc: str | Path | None = None) -> list[Path]:
    """Re-render every artifact's card (and ``doc``'s generated sections). Returns the paths
    written."""
    artifacts = [Path(a) for a in artifacts]
    written = [render_card(a) for a in artifacts]
    if doc is not None:
        update_document(doc, artifacts)
        written.append(Path(doc))
    return written


__all__ = ["artifact_section", "render_all", "update_document"]
