# @package _global_
# The base policy, fourth stage: preset=base_drift with a learning rate that decays to zero
# instead of following the KL. base_drift's 20-s nominal heading moved with every update under the
# adaptive rate (0.14-0.17 rad at iterations 300-600, 0.46 at 700, 32 trials each); a linear
# decay lets the last updates be small so the final checkpoint is a settled one. Start it from
# base_drift's weights:
#   python recipes/ppo_urma.py preset=base_settle init_from=<the previous stage's checkpoint>
# (a stage of pipeline=base_policy, configs/pipeline/base_policy.yaml, which chains them)
# Why: docs/base_policy.md (in full: git show 1d7f65d:docs/base_policy.md, "Run 5").
defaults:
  - base_drift
  - _self_
run_name: ppo_urma_base_settle
total_frames: 12_288_000      # 500 iterations of 1024 x 24 frames: the decay's length
ppo:
  lr: 2.0e-4                  # base_drift's adaptive rate sat at 2e-4 - 4.5e-4
  lr_schedule: linear         # to min_lr at total_frames
  min_lr: 1.0e-5
