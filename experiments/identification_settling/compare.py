"""Candidate explicit adapters side by side: their errors body by body on a dataset's validation
split (Oracle's states, steady bodies) and, where an abrupt-change evaluation of them exists,
their convergence after the change (README.md, "Training that settles").

    python experiments/identification_settling/compare.py \
        dataset=runs/datasets/identification out=runs/studies/settle/compare.json \
        name=path/to/adapter.pt[@path/to/abrupt/results.json] ...
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import torch

from embodyrl.data.body_errors import checkpoint_body_errors

SCALES = ("0.0", "0.1", "0.2", "0.3", "1.0")


def abrupt(results_path: str) -> dict:
    """Per change: never settled / envs, median and p90 (s) of the explicit model."""
    doc = json.loads(Path(results_path).read_text())
    out = {}
    for cond, models in doc["results"].items():
        c = models["explicit"]["convergence"]
        out[cond] = {k: c[k] for k in ("envs", "never_settled", "median_s", "p90_s")}
    return out


def line(name: str, row: dict) -> str:
    s = row["steady"]
    width = " ".join(
        f"{k}:{s['by_scale'][k]['width']['bias']:+.2f}" for k in SCALES if k in s["by_scale"]
    )
    m = {k: s["by_mass_offset"][k]["mass"] for k in ("-3.0", "5.0", "7.0")}
    mass = f"mass bias -3:{m['-3.0']['bias']:+.2f} 7:{m['7.0']['bias']:+.2f} kg"
    mass += f", +5 kg rmse {m['5.0']['rmse']:.2f} noise {m['5.0']['noise']:.2f}"
    text = f"{name:>16} | width bias {width} | {mass}"
    for cond, c in row.get("abrupt", {}).items():
        text += f"\n{'':>16} | {cond}: never {c['never_settled']}/{c['envs']}, "
        text += f"median {c['median_s']} s, p90 {c['p90_s']} s"
    return text


def main(argv: list[str]) -> None:
    args = dict(a.split("=", 1) for a in argv)
    dataset, out = args.pop("dataset"), Path(args.pop("out"))
    torch.set_num_threads(1)
    rows = {}
    for name, spec in args.items():
        adapter_path, _, results = spec.partition("@")
        steady = checkpoint_body_errors(adapter_path, dataset)
        rows[name] = {"adapter": adapter_path, "steady": steady}
        if results:
            rows[name]["abrupt"] = abrupt(results)
        print(line(name, rows[name]), flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"dataset": dataset, "adapters": rows}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
