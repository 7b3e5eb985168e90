"""Collect the adapter's dataset: roll the base (or adaptive) policy over the embodiment grid.

python recipes/collect.py                                        # configs/collect.yaml
python recipes/collect.py trajectories=36 steps=200 out_dir=runs/datasets/tiny
python recipes/collect.py trajectories=147456                    # the paper's 147M steps
python recipes/collect.py policy=adaptive adapter=<adapter.pt> out_dir=runs/datasets/round2

Rerun the same command to continue after Ctrl-C or a kill: finished trajectories are kept.
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

import sys

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from embodyrl.checkpoint import exit_on_bad_input
from embodyrl.config_utils import dataclass_from_dict
from embodyrl.data import CollectConfig, Collection


@hydra.main(config_path="../configs", config_name="collect", version_base="1.3")
@exit_on_bad_input
def main(cfg: DictConfig) -> None:
    values = OmegaConf.to_container(cfg, resolve=True)
    values.pop("hydra", None)
    torch_threads = values.pop("torch_threads", 1)
    config = dataclass_from_dict(CollectConfig, values, "collect")
    torch.set_num_threads(int(torch_threads or 1))
    try:
        card = Collection(config).run()
    except KeyboardInterrupt:
        print(f"\nstopped: finished trajectories are kept in {config.out_dir}; rerun to continue")
        sys.exit(130)
    counts = card["counts"]
    print(f"dataset: {config.out_dir}")
    print(f"trajectories: {counts['trajectories_finished']} ({counts['steps_finished']} steps)")
    train, val = counts["train"]["trajectories"], counts["val"]["trajectories"]
    print(f"train/val trajectories: {train}/{val}")
    print(f"collect seconds: {card['collect_seconds']}")


if __name__ == "__main__":
    main()
