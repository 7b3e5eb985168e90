# @package _global_
# The paper's full embodiment randomisation (final ranges) with the performance curriculum.
run_name: ppo_urma_embodiment
total_frames: 100_000_000
randomization:
  curriculum: true
