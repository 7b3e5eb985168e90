# Supervised training of an embodiment adapter on a collected dataset (recipes/collect.py).
#   python recipes/adapter_sl.py dataset=runs/datasets/embodiment                   # explicit LSTM
#   python recipes/adapter_sl.py dataset=... adapter.representation=latent
#   python recipes/adapter_sl.py dataset=... adapter.encoder=transformer adapter.window=50
#   python recipes/adapter_sl.py adapter_sl=smoke dataset=...                   # seconds
#   python recipes/adapter_sl.py adapter_sl=paper dataset=...                   # F = 128
#   python recipes/adapter_sl.py adapter_sl=gains dataset=...                   # + Kp, Kd
#   python recipes/adapter_sl.py resume=runs/adapter_sl/<run>                   # continue a run
defaults:
  - _self_
  - adapter_sl: null        # smoke | paper | gains
  - pipeline: null          # base_policy | adapter_explicit | adapter_latent | smoke ...

seed: 0
run_name: adapter_sl
dataset: runs/datasets/embodiment  # a dataset directory, or a list of them (their union)
base_policy: null           # base policy checkpoint: if given, must be the dataset's (sha256)
resume: null                # run directory to continue (its latest.pt; its own config and budget:
                            # only train.max_steps, train.max_minutes, threads, verify and
                            # logging.wandb_mode may be given again)
init_from: null             # adapter checkpoint to start from (weights, normalisers, sizes), e.g.
                            # RMA's round 2 on a policy=adaptive dataset of the same base policy
threads: 1                  # torch threads: more lose badly on a shared CPU (see docs/adaptation.md)
verify: true                # check every trajectory against the sha256 its collection recorded
                            # (false: skip it, for a dataset too large to read once at start)

adapter:                    # embodyrl.modules.adapters.AdapterConfig (CPU-sized defaults)
  representation: explicit  # explicit | latent
  encoder: lstm             # lstm | gru | mlp | transformer
  window: 20                # T steps (0.4 s at 50 Hz)
  embed_dim: 32             # F (the paper: 128, preset adapter_sl=paper; cost ~ F^2)
  joint_layers: 2
  heads: 4
  head_hidden: 64
  columns: [nominal, torque_limit, range_min, range_max]  # explicit: the paper's four; + kp, kd
                            # (adapter_sl=gains) for an evaluation whose bodies draw PD gains
  latent_target: adaptable  # latent: E_lat of the true `columns` completed with the canonical
                            # Go2 (the paper's target) | full: of the whole true description

train:
  batch_size: 128
  lr: 1.0e-3
  lr_schedule: constant     # constant | cosine: from lr down to min_lr at max_steps
  min_lr: 0.0
  loss: mse                 # mse (the paper's: the posterior mean) | l1 (the posterior median)
  weight_decay: 0.0
  max_grad_norm: 1.0
  max_steps: 20000
  max_minutes: null         # stop (and checkpoint) after this much training, all sessions
  eval_every: 250           # steps between validations (and checkpoints)
  val_windows: 8192         # validation windows, evenly spaced over the split (null: all)
  patience: 10              # stop after this many validations without a new best
  stats_windows: 16384      # training windows the target normalisers are computed from
  device: cpu               # where the adapter and its batches live: cpu | cuda | cuda:K

logging:
  project: embodyrl
  wandb_mode: offline       # offline | online | disabled

hydra:
  run:
    dir: runs/${run_name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
