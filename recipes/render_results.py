"""Regenerate what is generated from the committed result files: each shipped model's
MODEL_CARD.md, docs/results.md and the README's headline table.

python recipes/render_results.py
"""

from __future__ import annotations

import argparse
from pathlib import Path

from embodyrl.io import atomic_write
from embodyrl.reports.adapter_card import render_adapter_card
from embodyrl.reports.model_card import render_card
from embodyrl.reports.results_doc import check_sections, update_sections
from embodyrl.reports.results_page import headline_lines, results_page
from embodyrl.zoo import MODELS

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--artifacts", type=Path, default=ROOT / "artifacts")
    parser.add_argument("--doc", type=Path, default=ROOT / "docs" / "results.md")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    args = parser.parse_args(argv)
    # everything read and checked first, so a missing file writes nothing
    page, headline = results_page(args.artifacts), "\n".join(headline_lines(args.artifacts)) + "\n"
    check_sections(args.readme, ["headline"])
    for entry in MODELS.values():
        render = render_card if entry.kind == "policy" else render_adapter_card
        print(f"wrote {render(args.artifacts / entry.folder)}")
    atomic_write(args.doc, "\n".join(page))
    print(f"wrote {args.doc}")
    update_sections(args.readme, {"headline": headline})
    print(f"wrote {args.readme}")


if __name__ == "__main__":
    main()
