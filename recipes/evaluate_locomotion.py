"""Evaluate a trained URMA checkpoint on fixed embodiments (and export it with a model card).

python recipes/evaluate_locomotion.py checkpoint=<run>/checkpoints/latest.pt
python recipes/evaluate_locomotion.py checkpoint=... export_dir=artifacts/ppo_urma_nominal
python recipes/evaluate_locomotion.py checkpoint=... videos=[fr_leg_0.3]   # + a GIF each
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from embodyrl.eval.conditions import check_criteria, evaluate_conditions, record_condition_videos
from embodyrl.modules.loading import load_policy
from embodyrl.reports.model_card import export_run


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
    out_dir = Path(cfg.export_dir or HydraConfig.get().runtime.output_dir)
    videos = record_condition_videos(
        policy, list(cfg.videos), out_dir, num_steps=cfg.video_steps, seed=cfg.seed
    )
    for path in videos:
        print(f"video: {path}")
    if cfg.export_dir:
        card = export_run(cfg.checkpoint, cfg.export_dir, results, verdicts, cfg.notes, videos)
        print(f"model card: {card}")


if __name__ == "__main__":
    main()
