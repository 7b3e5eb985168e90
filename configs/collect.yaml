# Collect the embodiment dataset for the adapter (embodyrl.data.CollectConfig mirrors this).
#   python recipes/collect.py                                   # default size (see below)
#   python recipes/collect.py trajectories=36 steps=200 out_dir=runs/datasets/tiny
#   python recipes/collect.py trajectories=147456               # the paper's 147M steps (36 x 4096 x 1000)
#   python recipes/collect.py policy=adaptive adapter=<adapter.pt> out_dir=runs/datasets/round2
# Rerun the same command to continue a stopped collection (finished trajectories are kept).
out_dir: runs/datasets/embodiment  # runs/ is git-ignored: datasets are never committed
base_policy: artifacts/base_policy/policy.pt   # frozen base policy (its E_lat labels latents)
policy: oracle            # who acts: oracle (true description) | adaptive (adapter in the loop, RMA round 2)
adapter: null             # adapter checkpoint, for policy=adaptive
trajectories: 1440        # 10 x the 144 (embodiment, leg) pairs: 1.44M steps, ~3 GB, <= 12 min here
steps: 1000               # steps per trajectory (20 s); a fallen robot restarts in the same body
num_envs: 144             # trajectories rolled in parallel (one chunk)
seed: 0
val_fraction: 0.2         # 8:2 split by trajectory
exploration: deterministic  # deterministic (the mean action, as in evaluation) | random
batch_steps: 50           # collector batch length per env (memory only)
env: {}                   # overrides on the base policy's training env config
nuisance_terms: null      # null: the base policy's training randomisation, full ranges;
                          # band: the evaluation band's (Kp/Kd/strength 0.9-1.1, friction 0.7-1.3)
grid: {}                  # CollectionGrid: joint_limit_scales, trunk_mass_offsets, legs
threads: null             # MuJoCo threads (default: all cores)
torch_threads: 1          # policy inference at this batch gains nothing from more, and on a
                          # shared machine loses 4x (measured: 41 s vs 10 s a chunk at load 8)

hydra:
  run:
    dir: ${out_dir}/logs/${now:%Y-%m-%d_%H-%M-%S}  # collect.log of each (re)run
  output_subdir: null
  job:
    chdir: false
