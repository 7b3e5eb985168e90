# @package _global_
# The base policy at the paper's scale on one NVIDIA GPU (docs/gpu.md): preset=base's task,
# bodies and rewards, with physics on MuJoCo Warp, 4096 envs x 24 steps (98,304 frames per
# iteration, [S]'s batch), 5 epochs, and URMA at its reference sizes (URMAConfig's defaults,
# listed in full because ppo_urma.yaml sizes the model for a 2-core CPU). The adapter that goes
# with it is trained at the paper's F = 128: recipes/adapter_sl.py adapter_sl=paper.
#   python recipes/ppo_urma.py preset=gpu_paper
defaults:
  - base
  - _self_
run_name: ppo_urma_gpu_paper
num_envs: 4096
steps_per_env: 24
total_frames: 500_000_000     # about 5,100 iterations; about an hour at 150k frames/s
env:
  backend: warp
  warp_device: cuda
model:                        # = URMAConfig defaults
  latent_dim: 128
  mask_dim: 64
  core_sizes: [512, 256, 128]
  decoder_hidden: 128
  critic_sizes: [512, 256, 128]
ppo:
  epochs: 5
  minibatches: 4
eval:
  every: 100
  num_envs: 256
checkpoint:
  every: 50
