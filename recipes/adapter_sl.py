"""Train an embodiment adapter by supervised learning on a collected dataset.

python recipes/adapter_sl.py                        # quick start: collect a small dataset, train
python recipes/adapter_sl.py pipeline=adapter_explicit   # the shipped adapter, data included
python recipes/adapter_sl.py dataset=runs/datasets/embodiment                     # explicit LSTM
python recipes/adapter_sl.py dataset=... adapter.representation=latent
python recipes/adapter_sl.py adapter_sl=smoke dataset=...                     # a tiny run
python recipes/adapter_sl.py resume=runs/adapter_sl/<run>                     # continue

Config in (``configs/adapter_sl.yaml``) -> :func:`embodyrl.training.adapter_sl.train_adapter`
-> the run folder (``best.pt``, ``latest.pt``, ``metrics.csv``, W&B offline) and the best
validation metrics printed.
"""

from __future__ import annotations

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.training.adapter_sl import run_recipe
from embodyrl.training.pipeline import pipeline_spec, quickstart_wanted, run_pipeline


@hydra.main(config_path="../configs", config_name="adapter_sl", version_base="1.3")
@exit_on_bad_input
def main(cfg: DictConfig) -> None:
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("hydra", None)
    hydra_cfg = HydraConfig.get()
    if plain.get("pipeline") or quickstart_wanted(plain, hydra_cfg.overrides.task):
        run_pipeline(plain.get("pipeline") or pipeline_spec("quickstart"))  # collect + train
        return
    plain.pop("pipeline", None)
    status = run_recipe(plain, hydra_cfg.runtime.output_dir, list(hydra_cfg.overrides.task))
    if status:
        sys.exit(status)  # 130 / 143 / 129: stopped by a signal, after saving


if __name__ == "__main__":
    main()
