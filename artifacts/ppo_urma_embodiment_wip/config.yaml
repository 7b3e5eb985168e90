seed: 0
run_name: ppo_urma_embodiment
num_envs: 1024
steps_per_env: 24
total_frames: 100000000
max_minutes: 150
threads: null
resume: artifacts/ppo_urma_embodiment_wip/checkpoints/latest.pt
init_from: null
env: {}
randomization:
  curriculum:
    initial_level: 0.5
    step: 0.05
model:
  latent_dim: 32
  mask_dim: 32
  core_sizes:
  - 256
  - 128
  - 64
  decoder_hidden: 64
  critic_sizes:
  - 256
  - 128
  - 64
ppo:
  epochs: 3
  minibatches: 4
  lr: 0.001
  lr_schedule: adaptive
  target_kl: 0.01
  min_lr: 1.0e-05
  max_lr: 0.01
  clip_epsilon: 0.2
  clip_value: 0.2
  entropy_coeff: 0.01
  critic_coeff: 1.0
  gamma: 0.99
  lmbda: 0.95
  max_grad_norm: 1.0
  bf16_learn: auto
  bf16_collect: auto
eval:
  every: 25
  num_envs: 64
  steps: 1000
checkpoint:
  every: 10
  keep_last: 3
logging:
  project: embodyrl
  wandb_mode: offline
