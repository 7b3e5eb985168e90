# @package _global_
# The base policy, third stage: preset=base_heading plus what the base_heading stage lacked. Why
# each change: docs/base_policy.md (in full: git show 1d7f65d:docs/base_policy.md, "Run 4"). Start it from the second stage's weights:
#   python recipes/ppo_urma.py preset=base_drift init_from=<the previous stage's checkpoint>
# (a stage of pipeline=base_policy, configs/pipeline/base_policy.yaml, which chains them)
# (the critic gains two inputs; init_from widens its first layer with zero columns).
defaults:
  - base_heading
  - _self_
run_name: ppo_urma_base_drift
env:
  # The critic sees the heading drift (sin e, 1 - cos e): without it the value of a drifting
  # state is unobservable and the heading terms' credit is noise to the advantage.
  privileged_heading: true
  # Fail a trial in training as the evaluation does: any joint above the Go2's 15 rad/s.
  # base_heading failed 28 % of turning-in-place trials on speed under the penalty alone.
  terminate_above_joint_speed: 15.0
  commands:
    axis_only_prob: 0.4           # more pure lateral commands: base_heading lost 0.08 m/s of vy
  rewards:
    scales:
      # |drift| (rad): a gradient that does not vanish beyond 0.5 rad, where `heading` does,
      # so a circling robot (locked leg: 1.3-2.3 rad after base_heading) is pulled back.
      heading_drift: -1.0
