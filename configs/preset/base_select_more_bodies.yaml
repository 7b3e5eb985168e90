# @package _global_
# preset=base_select with twice run 6's share of constrained legs (joint_limit_scale.prob 0.15 ->
# 0.3), judged by the same checkpoint selection. Runs 12-13 left one reading untested: the
# description-driven gait for a restricted leg is under-trained (each restricted leg is 3.75 %
# of training legs at prob 0.15), so the Oracle's gait on FR 0.1 loses to the intact gait that
# No Adaptation plays; more constrained bodies should then widen the Oracle's lead, unless one
# hedging gait takes over again (the diagnosis of docs/base_policy.md, cause (a)). Start it
# from run 6's weights:
#   python recipes/ppo_urma.py preset=base_select_more_bodies init_from=artifacts/ppo_urma_embodiment/policy.pt
# Why: docs/base_policy.md ("Run 14").
defaults:
  - base_select
  - _self_
run_name: ppo_urma_base_select_more_bodies
total_frames: 3_932_160       # 160 iterations of 1024 x 24 frames: the decay's length (what fits the session)
randomization:
  terms:
    joint_limit_scale: {prob: 0.3}
