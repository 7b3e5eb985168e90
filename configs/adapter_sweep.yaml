# Adapter sweeps (embodyrl.training.adapter_sweep): one explicit adapter per variant, same
# dataset, seed and budget; writes <out_dir>/<sweep>.json, <sweep>.png, runs/<variant>/.
#   python recipes/adapter_sweep.py sweep=encoders dataset=runs/datasets/e2e budget.max_minutes=3
#   python recipes/adapter_sweep.py sweep=windows dataset=... budget.max_steps=5000
#   python recipes/adapter_sweep.py sweep=encoders adapter_sl=smoke dataset=...   # seconds
# The rerun of the same command continues (finished variants are not trained again).
defaults:
  - adapter_sl              # configs/adapter_sl.yaml: seed, adapter, train, logging (+ presets)
  - _self_

sweep: encoders             # encoders (lstm, gru, mlp, transformer at T=20) | windows (lstm, T in 5..100)
out_dir: artifacts/paper_eval
run_name: adapter_sweep

budget:                     # the same for every variant (train.max_steps / max_minutes)
  max_steps: ${train.max_steps}
  max_minutes: ${train.max_minutes}

hydra:
  run:
    dir: ${out_dir}/hydra/${sweep}/${now:%Y-%m-%d_%H-%M-%S}
