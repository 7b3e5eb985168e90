# Evaluate a PPO checkpoint on fixed embodiments and check the acceptance criteria.
#   python recipes/evaluate_locomotion.py checkpoint=<run>/checkpoints/latest.pt
#   python recipes/evaluate_locomotion.py checkpoint=... export_dir=artifacts/ppo_urma_nominal
checkpoint: ???
conditions: [nominal, nominal_forward, fr_leg_0.3, payload_5kg]
num_envs: 64
num_steps: null           # default: one full episode (1000 steps)
seed: 123
export_dir: null          # write policy.pt, MODEL_CARD.md, eval.json, learning_curve.png here
videos: []                # conditions to render as <export_dir or run dir>/<condition>.gif
video_steps: 250          # control steps per video (5 s)
notes: ""

hydra:
  run:
    dir: runs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
