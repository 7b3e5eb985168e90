# @package _global_
# The paper's full embodiment randomisation (final ranges) with the performance curriculum.
# On 2 CPU cores an env sees only a few 20-s episodes per hour, so the curriculum starts half
# way and moves in steps of 0.05 (the reference rule is 0 and 0.01); fine-tune from a nominal
# policy with init_from=<nominal checkpoint> to skip learning to walk again.
run_name: ppo_urma_embodiment
total_frames: 100_000_000
randomization:
  curriculum:
    initial_level: 0.5
    step: 0.05
