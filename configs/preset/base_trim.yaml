# @package _global_
# The base policy, fifth stage: preset=base_settle with the world-frame heading terms doubled.
# base_settle's Oracle and No Adaptation differ mostly in heading (tracking_xy and tracking_yaw agree
# to 0.01 on every hard body), and the heading a body ends with is set by a body-specific trim
# that only the description names: told +5 / +7 kg, the policy drifts 0.28 / 0.34 rad on the
# intact robot (0.15 told the truth), and a locked rear leg circles with either description
# although its yaw rate is observed. Doubling the terms that pay for holding the heading makes
# those trims worth learning. Start it from base_settle's weights:
#   python recipes/ppo_urma.py preset=base_trim init_from=<the previous stage's checkpoint>
# (a stage of pipeline=base_policy, configs/pipeline/base_policy.yaml, which chains them)
# Why: docs/base_policy.md (in full: git show 1d7f65d:docs/base_policy.md, "Run 6").
defaults:
  - base_settle
  - _self_
run_name: ppo_urma_base_trim
total_frames: 9_830_400       # 400 iterations of 1024 x 24 frames: the decay's length
env:
  rewards:
    scales:
      heading: 3.0            # 1.5
      heading_drift: -2.0     # -1.0
eval:
  every: 100
  num_envs: 32
  descriptions: [true, nominal]
  conditions:
    - nominal_forward
    - fr_leg_0.1
    - rr_locked
    - payload_7kg
