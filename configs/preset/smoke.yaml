# @package _global_
# Tiny run for tests: a few iterations of a small model on a few envs (well under a minute).
run_name: ppo_urma_smoke
num_envs: 8
steps_per_env: 8
total_frames: 192
model:
  latent_dim: 16
  mask_dim: 8
  core_sizes: [32, 32]
  decoder_hidden: 16
  critic_sizes: [32, 32]
ppo:
  epochs: 2
  minibatches: 2
eval:
  every: 2
  num_envs: 2
  steps: 10
checkpoint:
  every: 1
  keep_last: 2
env:
  episode_length: 20
