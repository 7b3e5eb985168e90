# @package _global_
# The base policy, seventh stage: preset=base_trim with locked *rear* legs as bodies of their
# own. Run 7 (preset=base_lock) locked half of every constrained leg: the locks got gaits, but a
# restricted FR range then read as a lock (No Adaptation above the Oracle on FR 0.1 and 0.3), and
# with its 3e-4 start the settled heading of run 6 was lost. Run 6's description already matters
# on the front locks and FR 0.1; it is the rear locks that circle with either description. So
# here only the rear legs' constrained draws are locked (half of them: 7.5 % of rear legs, 14 %
# of bodies), the front legs keep run 6's U[0, 0.5], and the learning rate starts where run 6's
# did. Start it from run 6's weights:
#   python recipes/ppo_urma.py preset=base_rear_lock init_from=artifacts/ppo_urma_embodiment/policy.pt
# Why: docs/base_policy.md ("Run 8").
defaults:
  - base_trim
  - _self_
run_name: ppo_urma_base_rear_lock
total_frames: 7_372_800       # 300 iterations of 1024 x 24 frames: the decay's length (what fitted the session)
randomization:
  terms:
    joint_limit_scale: {lock_prob: {RL: 0.5, RR: 0.5}}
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
