# @package _global_
# The base policy, ninth stage: run 6's weights with a small dose of locked rear legs and a low,
# decaying rate. Runs 7-9 gave a locked leg bodies of its own (lock_prob 0.5) and each lost some
# of run 6's settled gait: forward heading deviation 0.43 / 0.36 / 0.21 rad (run 6 0.13, target
# 0.17) and lateral speed 0.12 / 0.18 / 0.17 m/s (run 6 0.22, target 0.2); run 9's low tail from
# run 8's weights won part of the heading back but none of the lateral speed. This stage asks
# whether a smaller dose of lock bodies, added gently, keeps run 6's gait while the description
# starts to matter on a locked rear leg (run 8's one new win). Half run 8's lock share on the rear
# legs (3.75 % of rear legs, 7 % of bodies), the front legs as run 6, and run 9's 1e-4 -> 1e-5
# decay. Start it from run 6's weights:
#   python recipes/ppo_urma.py preset=base_rear_lock_low init_from=artifacts/ppo_urma_embodiment/policy.pt
# Why: docs/base_policy.md ("Run 10").
defaults:
  - base_rear_lock
  - _self_
run_name: ppo_urma_base_rear_lock_low
total_frames: 4_915_200       # 200 iterations of 1024 x 24 frames: the decay's length (what fits the session)
randomization:
  terms:
    joint_limit_scale: {lock_prob: {RL: 0.25, RR: 0.25}}
ppo:
  lr: 1.0e-4
