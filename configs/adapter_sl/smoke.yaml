# @package _global_
# Tiny run for tests: a small adapter for a few dozen steps (seconds).
run_name: adapter_sl_smoke
adapter:
  window: 5
  embed_dim: 16
  joint_layers: 1
  heads: 2
  head_hidden: 16
train:
  batch_size: 32
  max_steps: 30
  eval_every: 10
  val_windows: 64
  stats_windows: 256
logging:
  wandb_mode: disabled
