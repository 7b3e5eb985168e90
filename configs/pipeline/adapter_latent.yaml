# The shipped latent adapter (artifacts/adapter_latent) from scratch, data included: the
# Oracle's dataset (as pipeline=adapter_explicit, the evaluation band's nuisance draws in both
# collections), a latent LSTM adapter with the paper's
# target (latent_target=adaptable) trained 10,000 steps, then RMA's second round: 1,440
# trajectories rolled out with that adapter in the loop, labelled with the truth, and 10,000
# more steps on the union of both datasets.
# The previous shipped adapter (full-range nuisance) was this file at commit fc2ece8.
#   python recipes/adapter_sl.py pipeline=adapter_latent
name: adapter_latent
run_dir: runs/pipelines/adapter_latent
base_policy: base_policy
collect: ["++grid.joint_limit_scales=[0.0,0.1,0.2,0.3,0.4,0.5,1.0]", trajectories=1680,
          nuisance_terms=band]
train: [threads=2, train.max_steps=10000, adapter.representation=latent]
rounds: 2
round_data: adaptive
round_collect: [nuisance_terms=band]
round_train: [threads=2, train.max_steps=10000]
