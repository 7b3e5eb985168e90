# @package _global_
# Run 12's last checkpoint settled further, for the same checkpoint selection. On the validation
# seed run 12's iteration 240 (the end of its decay) had the description matter on FR 0.1, FL
# locked and +7 kg and passed 11 of the 12 criteria, short on lateral speed only (vy 0.180 of
# 0.2 m/s). This stage keeps run 12's bodies, gives lateral walking more pure commands
# (axis_only_prob 0.4 -> 0.5) and a low decay (5e-5 -> 1e-5), and keeps every 40th checkpoint;
# its candidates join run 6 and run 12's iteration 240 in the same selection. Start it from run
# 12's last checkpoint:
#   python recipes/ppo_urma.py preset=base_select_settle init_from=runs/ppo_urma_base_select/<run>/checkpoints/ckpt_000240.pt
# Why: docs/base_policy.md ("Run 13").
defaults:
  - base_select
  - _self_
run_name: ppo_urma_base_select_settle
total_frames: 2_949_120       # 120 iterations of 1024 x 24 frames: the decay's length
env:
  commands:
    axis_only_prob: 0.5       # run 12 at iteration 240: vy 0.180 m/s under a 0.3 m/s command
ppo:
  lr: 5.0e-5
