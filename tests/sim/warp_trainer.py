"""``smoke_trainer``: the PPO trainer of ``preset=smoke`` on the Warp backend (Warp's CPU
device) with a curriculum, for the tests that run PPO iterations on Warp."""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir

CONFIGS = str(Path(__file__).resolve().parents[2] / "configs")


def smoke_trainer(run_dir: Path, *overrides: str):
    """A ``PPOTrainer`` writing to ``run_dir``; ``overrides`` come after the common ones."""
    from embodyrl.training.ppo import PPOTrainer

    common = [
        "preset=smoke",
        "logging.wandb_mode=disabled",
        "threads=1",
        "eval.every=0",
        "++env.backend=warp",
        "+randomization.curriculum={initial_level:0.5,step:0.1}",
    ]
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = compose("ppo_urma", overrides=[*common, *overrides])
    return PPOTrainer(cfg, run_dir)
