# @package _global_
# The nominal Go2 with light randomisation (no joint limits, small mass/gain/friction spread,
# gentle pushes), no curriculum.
run_name: ppo_urma_nominal
total_frames: 30_000_000
max_minutes: 60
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
