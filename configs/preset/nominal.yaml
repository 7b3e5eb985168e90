# @package _global_
# The nominal Go2 with light randomisation.
run_name: ppo_urma_nominal
total_frames: 30_000_000
