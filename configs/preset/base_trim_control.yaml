# @package _global_
# The control for the lock stages: run 6's weights trained on, with run 6's own bodies (no locks)
# and run 10's schedule (1e-4 -> 1e-5 over 200 iterations). Runs 7-10 each added locked legs and
# each lost part of run 6's forward heading and its FR 0.1 ordering (Oracle above No Adaptation);
# this run changes nothing but the continued training, so it tells whether the locks cost those
# or whether any further training from run 6 does. Start it from run 6's weights:
#   python recipes/ppo_urma.py preset=base_trim_control init_from=artifacts/ppo_urma_embodiment/policy.pt
# Why: docs/base_policy.md ("Run 11").
defaults:
  - base_trim
  - _self_
run_name: ppo_urma_base_trim_control
total_frames: 4_915_200       # 200 iterations of 1024 x 24 frames: the decay's length (as run 10)
ppo:
  lr: 1.0e-4
eval:
  every: 100
  num_envs: 32
  descriptions: [true, nominal]
  conditions:
    - nominal_forward
    - fr_leg_0.1
    - rl_locked
    - rr_locked
    - payload_7kg
