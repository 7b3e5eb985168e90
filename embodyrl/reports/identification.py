"""The identification experiment's outputs: ``results.json`` (protocol, every table, the
paper's Table I), ``table.csv`` (a row per variant) and each table's PNG, from
:func:`embodyrl.training.identification.run_identification`'s result."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from embodyrl.config_utils import to_plain
from embodyrl.io import atomic_write
from embodyrl.reports.adapter_sweep import GROUPS, PAPER_TABLE_I, body_columns, plot_sweep

__all__ = ["identification_rows", "write_identification"]


def identification_rows(tables: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (table, variant): its encoder, T, normalised RMSE overall and per target
    group, the paper's Table I value (encoders only), steps, minutes, parameters, stop."""
    rows = []
    for table, data in tables.items():
        for variant, e in data["variants"].items():
            rmse, enc = e["val_rmse"], e["adapter"]["encoder"]
            paper = PAPER_TABLE_I.get(enc) if table == "encoders" else None
            row = {"table": table, "variant": variant, "encoder": enc,
                   "window": e["adapter"]["window"], "val_rmse_all_norm": rmse.get("all_norm"),
                   "paper_table_i": paper}  # fmt: skip
            row |= {f"val_rmse_{g}_norm": rmse.get(f"{g}_norm") for g in GROUPS}
            row |= body_columns(e.get("body_errors"))
            row |= {"steps": e["steps"], "minutes": round(e["wall_clock_s"] / 60, 3),
                    "params": e["params"], "stopped": e["stopped"]}  # fmt: skip
            rows.append(row)
    return rows


def write_identification(
    out_dir: str | Path, results: Mapping[str, Any], protocol: Mapping[str, Any]
) -> list[Path]:
    """Write the experiment's files into ``out_dir``; the paths written (JSON, CSV, PNGs)."""
    out = Path(out_dir)
    tables = results["tables"]
    doc = {"protocol": dict(protocol), "dataset": results["dataset"],
           "paper_table_i": PAPER_TABLE_I, "tables": tables}  # fmt: skip
    atomic_write(out / "results.json", json.dumps(to_plain(doc), indent=2) + "\n")
    rows = identification_rows(tables)
    with open(out / "table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    plots = [plot_sweep(data, out / f"{name}.png") for name, data in tables.items()]
    return [out / "results.json", out / "table.csv", *plots]
