# @package _global_
# The paper's full embodiment randomisation (final ranges) with the performance curriculum.
# The two identified parameters (joint-limit scale, trunk-mass offset) always span their full
# ranges, since they are what the policy reads in its description and what the adapter will
# estimate; the curriculum scales the nuisance terms (strength, gains, friction, pushes,
# gravity, offsets, initial pose) and the penalties. On 2 CPU cores an env sees only a few
# 20-s episodes per hour, so the curriculum starts half way and moves in steps of 0.05 (the
# reference rule is 0 and 0.01); fine-tune from a nominal policy with init_from=<checkpoint>
# to skip learning to walk again.
run_name: ppo_urma_embodiment
total_frames: 100_000_000
randomization:
  terms:
    joint_limit_scale: {curriculum: false}
    trunk_mass_offset: {curriculum: false}
  curriculum:
    initial_level: 0.5
    step: 0.05
eval:
  every: 50
  conditions: [fr_leg_0.3, payload_5kg]
