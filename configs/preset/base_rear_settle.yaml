# @package _global_
# The base policy, eighth stage: preset=base_rear_lock's bodies with a settling tail of its own.
# Run 8 (preset=base_rear_lock) made the description matter on a locked RL leg for the first
# time, but like run 7 it lost run 6's forward heading and lateral speed, and No Adaptation beat
# the Oracle on FR 0.1. Run 6's own periodic evaluation showed the same FR 0.1 reversal until its
# last, lowest-rate iterations, and neither lock run had that tail (last 100 iterations from
# 5.8e-5 in run 6, from 7.3e-5 in run 8). This stage keeps run 8's bodies and gives its weights
# a low, decaying rate (1e-4 -> 1e-5) to tell the two readings apart. Start it from run 8's weights
# (an init_from, not a resume, so that the decay is this preset's own):
#   python recipes/ppo_urma.py preset=base_rear_settle init_from=artifacts/ppo_urma_base_rear_lock/policy.pt
# Why: docs/base_policy.md ("Run 9").
defaults:
  - base_rear_lock
  - _self_
run_name: ppo_urma_base_rear_settle
total_frames: 7_372_800       # 300 iterations of 1024 x 24 frames: the decay's length
ppo:
  lr: 1.0e-4                  # run 8's rate at its iteration 150; run 6's at its 300
