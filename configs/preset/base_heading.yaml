# @package _global_
# The base policy, second stage: preset=base plus a world-frame heading reward, a stiffer
# hardware speed penalty and more frequent body changes inside an episode. Why each change:
# docs/base_policy.md (stage table; in full: git show 1d7f65d:docs/base_policy.md, "Run 3"). Start it from the first stage's weights:
#   python recipes/ppo_urma.py preset=base_heading init_from=<the previous stage's checkpoint>
# (a stage of pipeline=base_policy, configs/pipeline/base_policy.yaml, which chains them)
defaults:
  - base
  - _self_
run_name: ppo_urma_base_heading
env:
  rewards:
    heading_sigma: 0.1            # a 0.3-rad drift keeps 41 % of the term
    scales:
      # The drift from the heading the yaw-rate command integrates to: the first stage held
      # -0.02 rad/s of bias (0.43 rad in 20 s) and circled on a locked leg, both nearly free
      # under body-frame yaw-rate tracking. Walking straight on a locked leg needs to know
      # which leg it is, so this is also what gives the description its value.
      heading: 1.5
      # -2: 14 % of turning-in-place trials still crossed 15 rad/s.
      hardware_joint_speed: -4.0
randomization:
  # A body change about once per 7 s: right after one, only the description tells.
  mid_episode_prob: 0.003
  curriculum:
    initial_level: 0.9            # the first stage ended at a mean level of 0.92
eval:
  every: 100
  num_envs: 32
  descriptions: [true, nominal]   # watch Oracle against No Adaptation during training
  conditions:
    - nominal_forward
    - nominal_turning
    - fl_locked
    - {name: fr_leg_0.3_5kg, joint_limit_scale: {FR: 0.3}, trunk_mass_offset: 5.0, command: {vx: 0.5}}
