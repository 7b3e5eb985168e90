# The paper's Table I (LSTM, GRU, MLP and Transformer encoders at T = 20) and its window
# figure (the LSTM at T = 5, 10, 20, 50, 100): explicit adapters trained by adapter_sl's loop on
# one dataset, one seed and one budget, compared by validation RMSE of normalised targets.
# The dataset is the explicit adapter pipeline's (the paper's 36 embodiments plus the intact
# robot, 1,680 trajectories, the evaluation band's nuisance): collected into `dataset` when it
# is not there (~10 min), reused when it is, continued when a collection stopped. About 60 min
# in all on 2 cores.
#   python recipes/evaluate.py experiment=identification
#   python recipes/evaluate.py experiment=identification experiment.budget.max_steps=10000
#   python recipes/evaluate.py experiment=identification experiment.dataset=runs/datasets/mine
kind: identification
dataset: runs/datasets/identification_band   # null: <out_dir>/dataset
collect: ["++grid.joint_limit_scales=[0.0,0.1,0.2,0.3,0.4,0.5,1.0]", trajectories=1680,
          nuisance_terms=band]
train: [threads=2]                       # overrides of configs/adapter_sweep.yaml (adapter_sl.yaml)
tables: [encoders, windows]
budget: {max_steps: 2000, max_minutes: null}   # the same for every variant
smoke:
  dataset: null
  collect: [trajectories=10, steps=24, num_envs=5, batch_steps=8, threads=1,
            "++env.episode_length=10"]
  train: [adapter_sl=smoke, threads=1]
  tables: [encoders]
  budget: {max_steps: 3, max_minutes: null}
