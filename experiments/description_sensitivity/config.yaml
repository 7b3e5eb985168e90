# Sensitivity of a checkpoint's deterministic action to each description input
# (docs/evaluation.md, "Description sensitivity").
#   python experiments/description_sensitivity/run.py checkpoint=artifacts/base_policy/policy.pt \
#       out_dir=runs/sensitivity/base_policy states=640
checkpoint: ???
out_dir: null     # where sensitivity.json goes (default: the run dir)
states: 640       # states measured on (policy inputs from nominal-body rollouts)
envs: 64          # envs rolled out in parallel (at most `states`)
every: 30         # keep one state every this many control steps
seed: 0           # seeds the rollout (commands, sensor noise), the noise row and the permutation

hydra:
  run:
    dir: runs/sensitivity/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
