# @package _global_
# The nominal Go2 with light randomisation (no joint limits, small mass/gain/friction spread,
# gentle pushes), no curriculum: what `make train` runs. It stops at the first periodic
# evaluation that meets the walking criteria (configs/conditions/nominal_commands.yaml) or at
# its 15-minute cap, whichever comes first (resumable: resume=<latest.pt> max_minutes=<more>).
# The task settings below are the ones the honest evaluation needs (docs/evaluation.md): it
# adds sensor noise, judges lateral walking and turning on the spot, and fails a trial at
# 15 rad/s; the base policy's stages train with the same ones (preset=base).
run_name: ppo_urma_nominal
total_frames: 30_000_000
max_minutes: 15
stop_at_criteria: true
env:
  sensor_noise: {enabled: true}
  commands:
    axis_only_prob: 0.3           # pure vx, vy or yaw commands: lateral walking, turning in place
  rewards:
    scales:
      hardware_joint_speed: -2.0  # mean_j relu(|qdot| - 12 rad/s)^2: the 15 rad/s rule
randomization:
  terms:
    joint_limit_scale: false
    trunk_mass_offset: {range: [-1.0, 1.0]}
    motor_strength: {range: [0.9, 1.1]}
    kp_scale: {range: [0.9, 1.1]}
    kd_scale: {range: [0.9, 1.1]}
    friction: {range: [0.5, 1.25]}
    gravity_offset: false
    nominal_offset: {range: [-0.02, 0.02]}
    init_roll_pitch: {range: [-0.05, 0.05]}
    push: {range: [-0.5, 0.5], interval_s: 10.0}
eval:
  every: 50                       # each check costs ~75 s on 2 cores (4 conditions x 1000 steps)
  criteria: nominal_commands      # the walking criteria (and their four conditions)
