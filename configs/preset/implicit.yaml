# @package _global_
# The implicit end-to-end baseline (the paper's model (i), after LocoFormer): 1 s of the
# adapter's interaction history (env.history_window steps of embodyrl.adaptation.HistoryWindow)
# mapped straight to actions, no description and no estimate (embodyrl/modules/implicit.py).
# Trained with the PPO recipe on the shipped base policy's last-stage task and randomisation
# (preset=base_trim: restricted legs, payloads, nuisance draws, mid-episode changes), started
# from the nominal policy, i.e. from where the base policy's stages 2-8 started:
#   python recipes/ppo_urma.py preset=implicit                          # the base policy's budget
#   python recipes/ppo_urma.py preset=implicit total_frames=40_000_000  # another frame budget
#   python recipes/ppo_urma.py preset=implicit max_minutes=600          # ... or a time budget
#   python recipes/ppo_urma.py preset=implicit env.history_window=100   # 2 s of history
defaults:
  - base_trim
  - /actor: implicit           # the history window and encoder (configs/actor/implicit.yaml)
  - _self_
run_name: ppo_urma_implicit
init_from: artifacts/nominal_policy/policy.pt  # E_lat and D_act copied, the history encoder new
# The base policy had 80,830,464 frames after the nominal stage (stages 2-8 of
# configs/pipeline/base_policy.yaml); the implicit policy gets the same by default.
total_frames: 80_830_464
max_minutes: null
threads: 2
ppo:
  lr: 3.0e-4                  # base: a fresh Adam at 1e-3 moved a loaded policy by KL 0.4
  lr_schedule: adaptive       # base_trim's linear decay is sized for its 9.8M frames
