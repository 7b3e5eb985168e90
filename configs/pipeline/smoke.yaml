# Three tiny PPO stages chained (tests): the shape of pipeline=base_policy in seconds.
name: smoke
run_dir: runs/pipelines/smoke
stages:
  - {name: first, overrides: [preset=smoke, logging.wandb_mode=disabled, threads=1]}
  - {name: second, overrides: [preset=smoke, logging.wandb_mode=disabled, threads=1, ppo.lr=3.0e-4]}
  - {name: third, overrides: [preset=smoke, logging.wandb_mode=disabled, threads=1, total_frames=256]}
