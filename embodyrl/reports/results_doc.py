"""Regenerate the generated sections of a markdown document (docs/results.md) and the model
cards from the result files in the artifact folders.

A generated section sits between ``<!-- BEGIN GENERATED: <name> -->`` and
``<!-- END GENERATED: <name> -->``; everything outside the markers is left as written. An
artifact's ``eval.json`` fills the section named after the folder; every other result file
of :data:`RESULT_FILES` fills ``<folder>:<file stem>`` (e.g. ``adapter_sweep:encoders``).
"""

from __future__ import annotations

import importlib
import json
import re
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path

from embodyrl.io import atomic_write
from embodyrl.reports.model_card import render_card

_SECTION = re.compile(
    r"(<!-- BEGIN GENERATED: (?P<name>[\w.:\-]+) -->\n).*?(<!-- END GENERATED: (?P=name) -->)",
    re.DOTALL,
)

#: Result file in an artifact folder -> ``"module:function"`` that renders its parsed JSON as
#: markdown lines (imported only when such a file exists).
RESULT_FILES: dict[str, str] = {
    "eval.json": "embodyrl.reports.model_card:evaluation_lines",
    "encoders.json": "embodyrl.reports.adapter_sweep:sweep_lines",
    "windows.json": "embodyrl.reports.adapter_sweep:sweep_lines",
    "adaptation.json": "embodyrl.reports.adaptation_table:adaptation_lines",
    "identifiability.json": "embodyrl.reports.identifiability:identifiability_lines",
}


def _renderer(spec: str) -> Callable[[dict], list[str]]:
    module, function = spec.split(":")
    return getattr(importlib.import_module(module), function)


def section_name(artifact: str | Path, result_file: str) -> str:
    """The section a result file of an artifact folder fills."""
    name = Path(artifact).name
    return name if result_file == "eval.json" else f"{name}:{Path(result_file).stem}"


def artifact_sections(artifact: str | Path) -> dict[str, str]:
    """Every section one artifact folder's result files render to, by section name."""
    out = {}
    for filename, spec in RESULT_FILES.items():
        path = Path(artifact) / filename
        if path.is_file():
            lines = _renderer(spec)(json.loads(path.read_text()))
            out[section_name(artifact, filename)] = "\n".join(lines) + "\n"
    return out


def artifact_section(artifact: str | Path) -> str:
    """The evaluation section of one artifact folder, from its ``eval.json``."""
    return artifact_sections(artifact)[Path(artifact).name]


def check_sections(doc: str | Path, names: Iterable[str]) -> list[str]:
    """The ``GENERATED`` section names of ``doc`` in order; a ``ValueError`` naming those of
    ``names`` it has no markers for (checked before anything is written)."""
    found = [m.group("name") for m in _SECTION.finditer(Path(doc).read_text())]
    unmarked = sorted(set(names) - set(found))
    if unmarked:
        raise ValueError(f"{doc} has no '<!-- BEGIN GENERATED: name -->' section for {unmarked}")
    return found


def update_sections(doc: str | Path, sections: Mapping[str, str]) -> list[str]:
    """Replace each ``GENERATED: <name>`` section of ``doc`` named in ``sections`` (others are
    left as they are). Returns the names replaced; a name ``doc`` has no markers for is a
    ``ValueError`` naming it."""
    doc = Path(doc)
    text = doc.read_text()
    found = check_sections(doc, sections)

    def replace(m: re.Match) -> str:
        name = m.group("name")
        return m.group(0) if name not in sections else m.group(1) + sections[name] + m.group(3)

    atomic_write(doc, _SECTION.sub(replace, text))
    return [name for name in found if name in sections]


def update_document(doc: str | Path, artifacts: Iterable[str | Path]) -> list[str]:
    """:func:`update_sections` with every section of the given artifact folders."""
    sections: dict[str, str] = {}
    for artifact in artifacts:
        sections.update(artifact_sections(artifact))
    return update_sections(doc, sections)


def render_all(artifacts: Iterable[str | Path], doc: str | Path | None = None) -> list[Path]:
    """Re-render the card of every artifact with an ``eval.json`` and a ``policy.pt`` (and
    ``doc``'s generated sections from all of them). Returns the paths written."""
    artifacts = [Path(a) for a in artifacts]
    written = [
        render_card(a)
        for a in artifacts
        if (a / "eval.json").is_file() and (a / "policy.pt").is_file()
    ]
    if doc is not None:
        update_document(doc, artifacts)
        written.append(Path(doc))
    return written


def result_folders(root: str | Path) -> list[Path]:
    """Folders under ``root`` holding at least one result file of :data:`RESULT_FILES`."""
    return sorted(p for p in Path(root).iterdir() if any((p / f).is_file() for f in RESULT_FILES))


__all__ = [
    "RESULT_FILES",
    "artifact_section",
    "artifact_sections",
    "render_all",
    "result_folders",
    "section_name",
    "update_document",
    "update_sections",
]
