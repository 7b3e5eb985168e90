"""Evaluate a trained URMA checkpoint on fixed embodiments (and export it with a model card).

python recipes/evaluate_locomotion.py checkpoint=<run>/checkpoints/latest.pt
python recipes/evaluate_locomotion.py checkpoint=... export_dir=artifacts/ppo_urma_nominal
"""

from __future__ import annotations

import json

import hydra
from omegaconf import DictConfig

from embodyrl.eval.conditions import check_criteria, evaluate_conditions
from embodyrl.training.model_card import export_run
from embodyrl.training.policy_io import load_policy


@hydra.main(config_path="../configs", config_name="evaluate_locomotion", version_base="1.3")
def main(cfg: DictConfig) -> None:
    policy, state = load_policy(cfg.checkpoint)
    results = evaluate_conditions(
        policy,
        list(cfg.conditions),
        num_envs=cfg.num_envs,
        seed=cfg.seed,
        env_cfg=state["config"].get("env"),
        num_steps=cfg.num_steps,
    )
    verdicts = check_criteria(results)
    print(json.dumps({"results": results, "criteria": verdicts}, indent=2))
    if cfg.export_dir:
        card = export_run(cfg.checkpoint, cfg.export_dir, results, verdicts, cfg.notes)
        print(f"model card: {card}")


if __name__ == "__main__":
    main()
