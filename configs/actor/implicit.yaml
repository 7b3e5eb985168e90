# @package _global_
# The implicit end-to-end policy (the paper's model (i), after LocoFormer) in place of URMA told
# its description: 1 s of the adapter's interaction history (env.history_window steps of
# embodyrl.adaptation.HistoryWindow) mapped straight to actions, no description and no estimate
# (embodyrl/modules/implicit.py). Added to any task preset:
#   python recipes/ppo_urma.py preset=base_trim +actor=implicit init_from=<a URMA checkpoint>
# (pipeline=implicit and preset=implicit use it).
env:
  history_window: 50          # steps (1 s at 50 Hz; the adapters read 20)
implicit:
  hidden_sizes: [256, 128]    # per-joint MLP over the window, to URMA's latent
eval:
  descriptions: [true]        # it reads no description: a No Adaptation row would repeat it
