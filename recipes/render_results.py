"""Regenerate the model cards and the generated sections of docs/results.md from eval.json.

python recipes/render_results.py                      # every artifacts/*/ with a result file
python recipes/render_results.py artifacts/ppo_urma_nominal --doc docs/results.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

from embodyrl.reports.results_doc import render_all, result_folders

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", nargs="*", type=Path, help="artifact folders")
    parser.add_argument("--doc", type=Path, default=ROOT / "docs" / "results.md")
    args = parser.parse_args()
    artifacts = args.artifacts or result_folders(ROOT / "artifacts")
    for path in render_all(artifacts, args.doc):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
