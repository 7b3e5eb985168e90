# @package _global_
# The base policy: the embodiment preset's bodies, retuned so that the policy
# stays within the Go2's 15 rad/s hardware limit, sees sensor noise, tracks lateral and yaw
# commands, and has a reason to read its description. Why each change: docs/base_policy.md.
# Start it from the committed embodiment policy:
#   python recipes/ppo_urma.py preset=base init_from=<the previous stage's checkpoint>
# (a stage of pipeline=base_policy, configs/pipeline/base_policy.yaml, which chains them)
run_name: ppo_urma_base
total_frames: 100_000_000
env:
  sensor_noise: {enabled: true}
  # A scaled range is imposed physically only (stiff joint limits), as on the paper's hardware;
  # with the targets clamped into it, knowing the range changed nothing for that leg (docs/findings.md,
  # "Targets clamped"; in full: git show 1d7f65d:docs/base_policy.md, cause 2).
  clamp_targets_to_joint_range: false
  commands:
    axis_only_prob: 0.3           # pure vx, vy or yaw commands: lateral walking, turning in place
  # No speed termination: the committed policy, sampled as in training, would hit 15 rad/s
  # after a median 19 steps (20 rad/s: 69 steps); the squared penalty below does the work.
  terminate_above_joint_speed: null
  rewards:
    tracking_sigma: 0.15          # 0.25: standing under a 0.3 m/s lateral command kept 70 % of tracking_xy
    hardware_speed_limit: 15.0
    hardware_speed_soft: 0.8      # the penalty starts at 12 rad/s, what the nominal policy peaks at
    scales:                       # listed in full for the record (a partial mapping merges into the defaults)
      tracking_xy: 2.0
      tracking_yaw: 1.5           # 1.0: turning at 0.13 of 0.5 rad/s, circling with a locked leg
      pitch_roll: -5.0
      base_height: -30.0
      base_z_velocity: -2.0
      air_time: 0.2
      stand_still: -5.0
      joint_limit: -200.0
      joint_torque_limit: -200.0
      joint_velocity_limit: -10.0
      action_rate: -0.01
      torques: -2.0e-4
      roll_pitch_rate: -0.05
      hardware_joint_speed: -2.0  # mean_j relu(|qdot| - 12)^2: -0.013 per step at the old gait's mean
randomization:
  terms:
    # 0.25 per leg left 32 % of the bodies intact: one hedging gait won. At 0.15, 52 % are
    # intact and 37 % have one constrained leg.
    joint_limit_scale: {curriculum: false, prob: 0.15}
    trunk_mass_offset: {curriculum: false}
  # A body change inside an episode (on average once per 20 s): for the first steps after
  # it only the description tells the policy what changed.
  mid_episode_prob: 0.001
  curriculum:
    max_yaw_error: 0.3            # a circling robot is no success
    initial_level: 0.7            # the committed policy ended its run at 0.79
    step: 0.05
ppo:
  entropy_coeff: 0.005            # 0.01 held the action std at ~1 (0.3 rad of target noise)
  lr: 3.0e-4                      # a fresh Adam at 1e-3 moved the loaded policy by KL 0.4 in one iteration
eval:
  every: 50
  num_envs: 32
  conditions:
    - nominal_lateral
    - nominal_turning
    - fr_leg_0.3
    - payload_5kg
    - rl_locked
    - {name: fr_leg_0.3_5kg, joint_limit_scale: {FR: 0.3}, trunk_mass_offset: 5.0, command: {vx: 0.5}}
