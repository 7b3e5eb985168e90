"""An experiment's table and plots as one W&B run (offline by default: no server here).

The run holds ``table.csv`` as a ``wandb.Table`` named after the experiment, each PNG as a
``wandb.Image`` and the protocol as its config; ``wandb sync <run_dir>/wandb/offline-run-*``
uploads it later.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path

MODES = ("offline", "online", "disabled")


def check_mode(mode: str) -> str:
    """``mode`` if W&B knows it, else a ``ValueError`` naming it and the allowed ones."""
    if mode not in MODES:
        raise ValueError(f"wandb_mode={mode!r} is not allowed: use one of {list(MODES)}")
    return mode


def log_experiment(
    out_dir: str | Path,
    name: str,
    protocol: dict,
    plots: Sequence[Path],
    mode: str = "offline",
    project: str = "embodyrl-eval",
) -> Path | None:
    """Log ``out_dir/table.csv`` and ``plots`` to a W&B run under ``out_dir``; returns the run's
    directory (``None`` when ``mode="disabled"``)."""
    if check_mode(mode) == "disabled":
        return None
    os.environ.setdefault("WANDB_SILENT", "true")
    import wandb

    out = Path(out_dir)
    with open(out / "table.csv", newline="") as f:
        rows = list(csv.reader(f))
    settings = wandb.Settings(silent=True, console="off")
    run = wandb.init(project=project, name=name, dir=str(out), mode=mode, config=protocol,
                     settings=settings, reinit="create_new")  # fmt: skip
    try:
        run.log({f"{name}/table": wandb.Table(columns=rows[0], data=rows[1:])})
        images = {f"{name}/{p.stem}": wandb.Image(str(p)) for p in plots if p.suffix == ".png"}
        if images:
            run.log(images)
        return Path(run.dir).parent
    finally:
        run.finish()


__all__ = ["MODES", "check_mode", "log_experiment"]
