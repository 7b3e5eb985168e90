"""Sensitivity of a checkpoint's deterministic action to each description input
(docs/evaluation.md, "Description sensitivity").

python experiments/description_sensitivity/run.py checkpoint=<policy.pt> out_dir=<dir> states=640

Writes ``<out_dir>/sensitivity.json`` and prints the table (the results page does not show
it: docs/evaluation.md, "Description sensitivity").
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from probe import checkpoint_sensitivity, rollout_plan
from report import sensitivity_lines
from tqdm import tqdm

from embodyrl.io import atomic_write


@hydra.main(config_path=".", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    out_dir = Path(cfg.out_dir) if cfg.out_dir else Path(HydraConfig.get().runtime.output_dir)
    _, steps = rollout_plan(cfg.states, cfg.envs, cfg.every)  # also checks the three counts
    with tqdm(total=steps, desc="rollout", unit="step") as bar:
        data = checkpoint_sensitivity(
            cfg.checkpoint,
            cfg.states,
            envs=cfg.envs,
            every=cfg.every,
            seed=cfg.seed,
            tick=bar.update,
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    path = atomic_write(out_dir / "sensitivity.json", json.dumps(data, indent=2) + "\n")
    print("\n".join(sensitivity_lines(data)))
    print(f"results: {path}")


if __name__ == "__main__":
    main()
