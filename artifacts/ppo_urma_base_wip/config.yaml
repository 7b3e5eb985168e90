seed: 0
run_name: ppo_urma_base
num_envs: 1024
steps_per_env: 24
total_frames: 100000000
max_minutes: 80
threads: 2
resume: null
init_from: artifacts/ppo_urma_embodiment_v1/policy.pt
env:
  sensor_noise:
    enabled: true
  clamp_targets_to_joint_range: false
  commands:
    axis_only_prob: 0.3
  terminate_above_joint_speed: null
  rewards:
    tracking_sigma: 0.15
    hardware_speed_limit: 15.0
    hardware_speed_soft: 0.8
    scales:
      tracking_xy: 2.0
      tracking_yaw: 1.5
      pitch_roll: -5.0
      base_height: -30.0
      base_z_velocity: -2.0
      air_time: 0.2
      stand_still: -5.0
      joint_limit: -200.0
      joint_torque_limit: -200.0
      joint_velocity_limit: -10.0
      action_rate: -0.01
      torques: -0.0002
      roll_pitch_rate: -0.05
      hardware_joint_speed: -2.0
randomization:
  terms:
    joint_limit_scale:
      curriculum: false
      prob: 0.15
    trunk_mass_offset:
      curriculum: false
  mid_episode_prob: 0.001
  curriculum:
    max_yaw_error: 0.3
    initial_level: 0.7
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
  lr: 0.0003
  lr_schedule: adaptive
  target_kl: 0.01
  min_lr: 1.0e-05
  max_lr: 0.01
  clip_epsilon: 0.2
  clip_value: 0.2
  entropy_coeff: 0.005
  critic_coeff: 1.0
  gamma: 0.99
  lmbda: 0.95
  max_grad_norm: 1.0
  bf16_learn: auto
  bf16_collect: auto
eval:
  every: 50
  num_envs: 32
  steps: 1000
  conditions:
  - nominal_lateral
  - nominal_turning
  - fr_leg_0.3
  - payload_5kg
  - rl_locked
  - name: fr_leg_0.3_5kg
    joint_limit_scale:
      FR: 0.3
    trunk_mass_offset: 5.0
    command:
      vx: 0.5
  video: false
  video_condition: null
  video_steps: 250
checkpoint:
  every: 10
  keep_last: 3
blowup:
  warn_rate: 0.01
  fail_after: 20
logging:
  project: embodyrl
  wandb_mode: offline
