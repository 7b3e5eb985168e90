"""Train URMA on the Go2 with PPO (TorchRL collector, GAE, ClipPPOLoss).

python recipes/ppo_urma.py                       # defaults (configs/ppo_urma.yaml)
python recipes/ppo_urma.py preset=smoke          # a tiny run (tests)
python recipes/ppo_urma.py preset=nominal        # the nominal Go2
python recipes/ppo_urma.py preset=embodiment     # full randomisation + curriculum
python recipes/ppo_urma.py resume=<run>/checkpoints/latest.pt
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from embodyrl.training.ppo import PPOTrainer, run_dir_for_resume


@hydra.main(config_path="../configs", config_name="ppo_urma", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_dir = (
        run_dir_for_resume(cfg.resume) if cfg.resume else Path(HydraConfig.get().runtime.output_dir)
    )
    trainer = PPOTrainer(cfg, run_dir)
    metrics = trainer.train()
    print(f"run dir: {run_dir}")
    for key in sorted(k for k in metrics if k.startswith(("eval/", "train/"))):
        print(f"{key}: {metrics[key]:.4f}")


if __name__ == "__main__":
    main()
