"""Train one adapter per variant of a named sweep on the same data and budget, and report.

python recipes/adapter_sweep.py sweep=encoders dataset=runs/datasets/e2e budget.max_minutes=3
python recipes/adapter_sweep.py sweep=windows dataset=runs/datasets/e2e budget.max_steps=5000

Config in (``configs/adapter_sweep.yaml``, which composes ``configs/adapter_sl.yaml``) ->
:func:`embodyrl.training.adapter_sweep.run_named_sweep` -> ``<out_dir>/<sweep>.json``, the
PNG of :func:`embodyrl.reports.adapter_sweep.plot_sweep` beside it and the table printed.
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.reports.adapter_sweep import plot_sweep, sweep_lines
from embodyrl.training.adapter_sweep import run_named_sweep
from embodyrl.training.pipeline import refuse_keys_the_recipe_lacks


@hydra.main(config_path="../configs", config_name="adapter_sweep", version_base="1.3")
@exit_on_bad_input
def main(cfg: DictConfig) -> None:
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("hydra", None)
    refuse_keys_the_recipe_lacks(plain, "adapter_sweep")
    if plain.get("threads"):
        torch.set_num_threads(int(plain["threads"]))
    name, out_dir, budget = plain.pop("sweep"), Path(plain.pop("out_dir")), plain.pop("budget")
    data = run_named_sweep(plain, name, out_dir, budget)
    png = plot_sweep(data, out_dir / f"{name}.png")
    print("\n".join(sweep_lines(data)))
    print(f"\nwrote {out_dir / f'{name}.json'} and {png}")


if __name__ == "__main__":
    main()
