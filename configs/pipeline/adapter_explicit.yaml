# The shipped explicit adapter (artifacts/adapter_explicit) from scratch, data included, on the
# shipped base policy: the Oracle's dataset over the paper's 36 embodiments plus the intact
# robot (1,680 trajectories, 1.68M steps) with the evaluation band's nuisance draws (Kp, Kd and
# motor strength 0.9-1.1, no gravity offset or pushes: full-range draws hide the restriction,
# docs/findings.md), an explicit LSTM adapter trained 10,000 steps, then a second round on the
# same data with a cosine rate (round_data=reuse: more training on the Oracle's states beat
# RMA's adaptive round 2 on the range; experiments/identification_settling).
# The previous shipped adapter (full-range nuisance) was this file at commit fc2ece8.
#   python recipes/adapter_sl.py pipeline=adapter_explicit                         # ~25 min + collection
#   python recipes/adapter_sl.py pipeline=adapter_explicit pipeline.round_data=adaptive  # RMA's round 2
name: adapter_explicit
run_dir: runs/pipelines/adapter_explicit
base_policy: base_policy       # a zoo name or a checkpoint path
collect: ["++grid.joint_limit_scales=[0.0,0.1,0.2,0.3,0.4,0.5,1.0]", trajectories=1680,
          nuisance_terms=band]
train: [threads=2, train.max_steps=10000, adapter.representation=explicit]
rounds: 2                      # round r >= 2 starts from round r - 1's adapter
round_data: reuse              # adaptive: collect with the adapter in the loop, train on the union
round_collect: []              # collect.yaml's defaults: 1,440 trajectories
round_train: [threads=2, train.max_steps=10000, train.lr_schedule=cosine, train.min_lr=1e-5,
              train.patience=1000]   # the whole schedule; best.pt is the best validation
