# @package _global_
# The base policy, sixth stage: preset=base_trim with locked legs as bodies of their own. Under
# runs 2-6 a constrained leg (15 % per leg) drew its scale from U[0, 0.5], so a fully locked leg
# was a measure-zero body (scales below 0.05: 0.75 % of training legs), and no run learnt to
# walk straight on a locked rear leg with either description: both rows circle, so the
# description could not matter there. Here half of the constrained legs are locked (f = 0):
# 7.5 % of legs, 27 % of bodies with at least one lock; the share of intact bodies (52 %) is
# unchanged, so this does not bring back run 1's hedging gait. Start it from run 6's weights:
#   python recipes/ppo_urma.py preset=base_lock init_from=artifacts/ppo_urma_embodiment/policy.pt
# Why: docs/base_policy.md ("Run 7").
defaults:
  - base_trim
  - _self_
run_name: ppo_urma_base_lock
total_frames: 9_830_400       # 400 iterations of 1024 x 24 frames: the decay's length (as run 6)
randomization:
  terms:
    joint_limit_scale: {lock_prob: 0.5}
ppo:
  lr: 3.0e-4                  # a new gait to learn for the locks: run 6 started at 2e-4
eval:
  every: 200
  num_envs: 32
  descriptions: [true, nominal]
  conditions:
    - nominal_forward
    - fr_leg_0.1
    - rl_locked
    - rr_locked
    - payload_7kg
