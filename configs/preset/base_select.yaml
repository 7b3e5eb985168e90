# @package _global_
# The base policy, a run for checkpoint selection: run 8's bodies (preset=base_rear_lock: half of
# the rear legs' constrained draws locked) from run 6's weights, with every 40th checkpoint kept
# for good. Runs 7-11 showed that which hard conditions the description helps on moves between
# checkpoints of one run by more than any change of settings moved it, and that run 6's final
# checkpoint is itself one such draw. So this run is not judged by its last checkpoint: its kept
# checkpoints (and run 6's, as iteration 0) are compared by recipes/select_checkpoint.py on a
# validation seed that the test evaluation (seed 123) never uses, and only the selected one is
# evaluated on the test trials. Start it from run 6's weights:
#   python recipes/ppo_urma.py preset=base_select init_from=artifacts/ppo_urma_embodiment/policy.pt
# Why: docs/base_policy.md ("Run 12").
defaults:
  - base_rear_lock
  - _self_
run_name: ppo_urma_base_select
total_frames: 5_898_240       # 240 iterations of 1024 x 24 frames: the decay's length (what fits the session)
ppo:
  lr: 1.5e-4                  # between run 8's 2e-4 and run 10's 1e-4
checkpoint:
  keep_every: 40              # the selection's candidates: iterations 40, 80, ..., 240
eval:
  every: 0                    # the selection evaluates the candidates instead (more conditions, its own seed)
