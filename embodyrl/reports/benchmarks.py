"""Benchmark result files and the benchmark section of docs/results.md rendered from them.

``benchmarks/*.py --out FILE`` calls :func:`write_record`: ``{name, command, machine, commit,
rows, targets, note}`` as JSON (kept runs go to ``artifacts/benchmarks/<name>.json``);
``python recipes/render_results.py`` turns every file there into a table. Only ratios measured
within one run compare across machines; the absolute rates are that machine's, at the load
average recorded beside them.
"""

from __future__ import annotations

import json
import shlex
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.provenance import git_commit, machine
from embodyrl.reports.tables import markdown_table

__all__ = ["benchmark_lines", "target", "write_record"]


def _cell(value: Any) -> str:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"


def _commit(commit: str | None) -> str:
    """The commit's first 12 hex digits, keeping ``-dirty``."""
    sha, dirty, _ = str(commit or "unknown").partition("-dirty")
    return sha[:12] + ("-dirty" if dirty else "")


def _machine(m: Mapping[str, Any]) -> str:
    bf16 = ", ".join(m.get("bf16_units") or []) or "none"
    return (f"{m.get('cpu')}, {m.get('cores')} cores, AVX2 {'yes' if m.get('avx2') else 'no'}, "
            f"bfloat16 units {bf16}, load average {m.get('load_average')}")  # fmt: skip


def _record_lines(record: Mapping[str, Any]) -> list[str]:
    rows = record.get("rows") or []
    head = list(rows[0]) if rows else []
    lines = [f"### {record['name']}", "", f"`{record['command']}` on {_machine(record['machine'])}"
             f"; commit `{_commit(record.get('commit'))}`.", ""]  # fmt: skip
    if rows:
        lines += [*markdown_table(head, ([_cell(r.get(k)) for k in head] for r in rows)), ""]
    for target in record.get("targets") or []:
        verdict = "met" if target["met"] else "**not met**"
        lines.append(f"- {target['target']}: {_cell(target['value'])}, {verdict}")
    if record.get("note"):
        lines += ["", record["note"]]
    return [*lines, ""]


def benchmark_lines(folder: str | Path) -> list[str]:
    """One subsection per result file in ``folder`` (sorted by name); none: no lines."""
    paths = sorted(Path(folder).glob("*.json")) if Path(folder).is_dir() else []
    if not paths:
        return []
    lines = ["## Speed (benchmarks)", "",
             "Each table is one run of the script named, both sides of every ratio measured in "
             "that run; absolute rates are that machine's at the load average given. Rerun: "
             "the command with `--out artifacts/benchmarks/<name>.json`, then "
             "`python recipes/render_results.py`.", ""]  # fmt: skip
    for path in paths:
        lines += _record_lines(json.loads(path.read_text()))
    return lines


def target(text: str, value: float, met: bool) -> dict[str, Any]:
    """One target line: what it asks, the measured value, met or not."""
    return {"target": text, "value": value, "met": bool(met)}


def write_record(out: str | Path, rows: list[dict[str, Any]],
                 targets: list[dict[str, Any]] | None = None, note: str = "", *,
                 name: str | None = None, command: str | None = None) -> Path:  # fmt: skip
    """Write ``{name, command, machine, commit, rows, targets, note}`` as JSON to ``out``;
    returns the path. ``name`` and ``command`` default to the running script's (its file's
    stem, ``python`` + its command line)."""
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    name = name or Path(sys.argv[0]).stem
    command = command or shlex.join(["python", *sys.argv])
    record = {"name": name, "command": command, "machine": machine(), "commit": git_commit(),
              "rows": rows, "targets": targets or [], "note": note}  # fmt: skip
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path
