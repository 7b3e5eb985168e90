"""Write the runs table's data (``runs.json``) from artifact folders and print the table.

python experiments/runs_table/run.py <artifact folder> [<artifact folder> ...] --out <dir>/runs.json

(the folders of the base policy's earlier runs are at commit ``1d7f65d``: ``git worktree add``
it to rerun the committed table).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from table import run_rows, runs_lines

from embodyrl.io import atomic_write


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("artifacts", nargs="+", type=Path, help="artifact folders (table order)")
    parser.add_argument("--out", type=Path, required=True, help="the runs.json to write")
    args = parser.parse_args(argv)
    data = run_rows(args.artifacts)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out, json.dumps(data, indent=2) + "\n")
    print("\n".join(runs_lines(data)))
    print(f"\nwrote {args.out}")
    return args.out


if __name__ == "__main__":
    main()
