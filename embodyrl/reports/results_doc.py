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
    folder called ``<name>`` (sections of artifacts not given are left as they are). Returns
    the names replaced; an artifact without a section is a ``ValueError`` naming it."""
    doc = Path(doc)
    text = doc.read_text()
    by_name = {Path(a).name: Path(a) for a in artifacts}
    found = [m.group("name") for m in _SECTION.finditer(text)]
    unmarked = sorted(set(by_name) - set(found))
    if unmarked:
        raise ValueError(
            f"{doc} has no '<!-- BEGIN GENERATED: name -->' section for artifacts {unmarked}"
        )

    def replace(m: re.Match) -> str:
        name = m.group("name")
        if name not in by_name:
            return m.group(0)
        return m.group(1) + artifact_section(by_name[name]) + m.group(3)

    atomic_write(doc, _SECTION.sub(replace, text))
    return [name for name in found if name in by_name]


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
