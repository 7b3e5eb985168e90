"""Combine the base policy's evaluations (No Adaptation; the Oracle: told the truth in the
adapters' columns) with one adaptive evaluation per adapter into adaptation.json: every row,
the share of the gap closed, the targets (embodyrl/reports/adaptation.py).

python recipes/evaluate_locomotion.py checkpoint=<policy> adapter=<x>/best.pt descriptions=[] \
    eval_conditions=[hardware,nominal_commands,locked_legs] export_dir=...   # per adapter
python recipes/adaptation_report.py --base artifacts/<policy>/eval.json \
    --oracle artifacts/<policy>/eval_adaptable.json \
    --adapter explicit=artifacts/<x>/eval.json --adapter latent=artifacts/<y>/eval.json \
    --out artifacts/paper_eval/adaptation.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from embodyrl.io import atomic_write
from embodyrl.reports.adaptation import combine
from embodyrl.reports.adaptation_table import adaptation_lines


def _adapter(value: str) -> tuple[str, Path]:
    label, sep, path = value.partition("=")
    if not sep or not label or not path:
        raise argparse.ArgumentTypeError(f"--adapter {value!r}: write LABEL=PATH/eval.json")
    return label, Path(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, required=True, help="eval.json: true + nominal rows")
    parser.add_argument(
        "--oracle",
        type=Path,
        help="eval.json holding the adaptable row, the Oracle (without it: the true row)",
    )
    parser.add_argument(
        "--adapter",
        type=_adapter,
        action="append",
        required=True,
        help="LABEL=eval.json holding the adaptive row (repeat per adapter)",
    )
    parser.add_argument("--out", type=Path, required=True, help="adaptation.json to write")
    args = parser.parse_args()
    labels = [label for label, _ in args.adapter]
    if len(set(labels)) != len(labels):
        parser.error(f"--adapter labels must differ, got {labels}")
    paths = {"base": args.base, **({"oracle": args.oracle} if args.oracle else {}),
             **dict(args.adapter)}  # fmt: skip
    evals = {label: json.loads(path.read_text()) for label, path in args.adapter}
    oracle = json.loads(args.oracle.read_text()) if args.oracle else None
    data = combine(json.loads(args.base.read_text()), evals, paths=paths, oracle_eval=oracle)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out, json.dumps(data, indent=2) + "\n")
    print("\n".join(adaptation_lines(data)))
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
