# The paper's experiments (docs/evaluation.md, "The paper's experiments"):
#   python recipes/evaluate.py experiment=sweeps           # or abrupt, hardware, gaits
#   python recipes/evaluate.py experiment=hardware size=smoke experiment.trials=4
# Each writes results.json, table.csv and PNG plots to out_dir, with partial.json after every
# (condition, model) pair: the same command resumes an interrupted run.
defaults:
  - experiment: hardware
  - _self_
size: full        # full | smoke (the experiment file's smoke: overrides)
out_dir: null     # default: runs/evaluate/<experiment>_<size>
wandb_mode: offline   # offline | online | disabled: the table and plots as one W&B run
seed_from: null   # a published experiment (its folder; with experiment=all their parent, e.g.
                  # artifacts/paper_eval): a new out_dir starts from its pairs, so only models
                  # whose files differ or that are added run (+experiment.implicit=<ckpt>)

hydra:
  run:
    dir: runs/evaluate/hydra/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
