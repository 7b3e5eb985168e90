# `python recipes/adapter_sl.py` with no arguments (and no dataset at its default path): a
# small Oracle dataset collected with the shipped base policy (42 embodiments x 8 trajectories
# of 20 s, 336k steps, ~0.7 GB under runs/pipelines/quickstart; reused when it is there) and an
# explicit LSTM adapter trained on it for up to 8,000 steps. Measured on 2 idle AMD EPYC cores
# (2026-12-20): 6 min 27 s in all (collection 1 min 17 s; early stopping at step 4,500, best
# validation RMSE 0.954 of the mean predictor's: a quick start; the shipped adapter reaches 0.765 on its own validation split).
# Then: python recipes/evaluate_locomotion.py checkpoint=base_policy \
#           adapter=runs/pipelines/quickstart/2_train_r1/best.pt
name: quickstart
run_dir: runs/pipelines/quickstart
base_policy: base_policy
collect: ["++grid.joint_limit_scales=[0.0,0.1,0.2,0.3,0.4,0.5,1.0]", trajectories=336]
train: [threads=2, train.max_steps=8000, adapter.representation=explicit]
rounds: 1
